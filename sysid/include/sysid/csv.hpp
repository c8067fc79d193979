#pragma once
// CSV input and output with the rules of the command-line contract (docs: ../shared/specs/CLI.md):
// a header row, one numeric column per signal, blank lines, '#' comment lines and CRLF accepted;
// anything else malformed is an error "path:line:column: what, the value, what was expected".

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace sysid {

/// A numeric table read from CSV. Empty fields are stored as NaN and flagged in `empty`, so a
/// consumer can accept them where the layout allows (the last row of a `sindy record` episode has
/// no action) and reject them with their line and column everywhere else. The text "nan", "inf"
/// and the like is never accepted.
struct Table {
  /// The file the table came from (or the name given to ParseCsv), for messages.
  std::string source;
  /// Column names in file order; unique, non-empty.
  std::vector<std::string> names;
  /// rows × columns, row-major in the file order.
  Eigen::MatrixXd values;
  /// The 1-based line in the file of each row (comment and blank lines are skipped).
  std::vector<long> lines;
  /// The 1-based column (character position) of the start of each field: rows × columns.
  /// Only kept for rows that hold an empty field, see `empty_cells`.
  struct Cell {
    long row;
    int column;
  };
  /// The cells that were empty in the file (their value is NaN).
  std::vector<Cell> empty_cells;
  /// 1-based character position of each field in its line: rows × columns (int32 to stay small).
  Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> field_columns;

  long num_rows() const { return static_cast<long>(values.rows()); }
  /// Index of the column named `name`, or -1.
  int ColumnIndex(std::string_view name) const;
  /// Index of the column named `name`; throws std::runtime_error
  /// "path:1:1: no column 'x' (needed as <role>); the columns are t, y, u" when absent.
  int RequireColumn(std::string_view name, std::string_view role) const;
  /// Throws std::runtime_error "path:line:column: <what>" for the cell (row, column index).
  [[noreturn]] void ThrowAtCell(long row, int column, std::string_view what) const;
};

/// Reads a CSV file. Throws std::runtime_error naming path, line and column for: a missing or
/// unreadable file, an empty file, a header without data rows, an empty or duplicated column name,
/// a field that is not a number (including NaN and Inf), a row with too few or too many fields.
/// A UTF-8 byte-order mark is an error (it would silently rename the first column).
Table ReadCsv(const std::filesystem::path& path);
/// The same on text in memory; `source` names it in messages.
Table ParseCsv(std::string_view text, std::string_view source);

/// The shortest decimal text that reads back to exactly `value` (std::to_chars round trip).
std::string FormatDouble(double value);

/// Writes `contents` to `path` atomically: to a temporary file in the same directory, flushed,
/// then renamed over `path`. On any failure the temporary is removed, `path` is untouched, and a
/// std::runtime_error names the path and the reason.
void WriteFileAtomically(const std::filesystem::path& path, std::string_view contents);

/// Formats a header and rows (every double with FormatDouble; NaN written as an empty field).
std::string FormatCsv(const std::vector<std::string>& names, const Eigen::MatrixXd& values);
/// FormatCsv + WriteFileAtomically.
void WriteCsv(const std::filesystem::path& path, const std::vector<std::string>& names,
              const Eigen::MatrixXd& values);

}  // namespace sysid
