#pragma once
// The fuzz targets' common part: the readers take file paths, so each input is written to a
// file of this process's own (the target runs one input at a time) and read back from there.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace hoplan::fuzz {

inline std::string input_file(const std::uint8_t* data, std::size_t size, const char* extension) {
  static const std::string path =
      (std::filesystem::temp_directory_path() / ("hoplan_fuzz_" + std::to_string(::getpid()) + extension)).string();
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

}  // namespace hoplan::fuzz
