// libFuzzer target: the .npy reader (hoplan infer's input). A bad file must throw one
// std::exception, never crash, hang or allocate what the file cannot hold.
#include <exception>

#include "host/tensor/npy.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)hoplan::load_npy(hoplan::fuzz::input_file(data, size, ".npy"));
  } catch (const std::exception&) {
  }
  return 0;
}
