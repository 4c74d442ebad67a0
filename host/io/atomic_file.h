#pragma once
// One way to write a result file: all of it or nothing. The bytes go to a temporary
// sibling whose name is unique to the process, thread and call (so two writers of one
// path never share a temporary), are checked, fsync'ed, and only then renamed over the
// path. Any failure (a full disk, a file-size limit, a directory where the file should
// be) removes the temporary and throws std::runtime_error naming the path and the cause;
// the path then still holds what it held before. The directory must exist.
#include <filesystem>
#include <string_view>

namespace hoplan::io {

void write_file_atomic(const std::filesystem::path& path, std::string_view bytes);

}  // namespace hoplan::io
