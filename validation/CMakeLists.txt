# validation: filled in by the validation issue.
