// placeholder: implemented by the integrators work.
