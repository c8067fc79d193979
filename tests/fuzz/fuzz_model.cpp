// libFuzzer target: the model-file reader. It must accept a valid model or throw
// std::runtime_error with the reason; an accepted model must write and read back identically.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

#include "sysid/model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const sysid::SparseModel model = sysid::SparseModel::FromJson(text, "fuzz.json");
    const sysid::SparseModel back = sysid::SparseModel::FromJson(model.ToJson(model.metadata_json()), "back");
    if (!(back.coefficients().array() == model.coefficients().array()).all()) std::abort();
    if (back.library().names() != model.library().names()) std::abort();
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
