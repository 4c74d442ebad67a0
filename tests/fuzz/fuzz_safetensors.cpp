// libFuzzer target: the .safetensors reader (the network's weights): the header, then
// every tensor it names.
#include <exception>

#include "host/nn/safetensors.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto st = hoplan::nn::SafeTensors::open(hoplan::fuzz::input_file(data, size, ".safetensors"));
    for (const auto& name : st.names()) {
      try {
        (void)st.read(name);
      } catch (const std::exception&) {
      }
    }
  } catch (const std::exception&) {
  }
  return 0;
}
