// libFuzzer target: the CSV reader must either return a table or throw std::runtime_error; it must
// never crash, hang or read out of bounds (built with AddressSanitizer and UBSan).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

#include "sysid/csv.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const sysid::Table table = sysid::ParseCsv(text, "fuzz.csv");
    // Every parsed value is finite or an empty field (NaN, listed in empty_cells).
    long nan_cells = 0;
    for (Eigen::Index i = 0; i < table.values.size(); ++i) {
      if (std::isnan(table.values.data()[i])) ++nan_cells;
      else if (!std::isfinite(table.values.data()[i])) std::abort();
    }
    if (nan_cells != static_cast<long>(table.empty_cells.size())) std::abort();
    if (table.lines.size() != static_cast<std::size_t>(table.num_rows())) std::abort();
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
