#include "host/io/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <functional>
#include <stdexcept>
#include <string>
#include <thread>

namespace hoplan::io {
namespace fs = std::filesystem;

namespace {

std::string unique_suffix() {
  static std::atomic<unsigned long> counter{0};
  return ".tmp." + std::to_string(::getpid()) + "." + std::to_string(std::hash<std::thread::id>{}(std::this_thread::get_id()) % 100000) +
         "." + std::to_string(counter.fetch_add(1));
}

[[noreturn]] void fail(const fs::path& path, const fs::path& tmp, const std::string& what, int err) {
  std::error_code ignored;
  fs::remove(tmp, ignored);
  throw std::runtime_error(path.string() + ": " + what + (err ? std::string(": ") + std::strerror(err) : std::string()));
}

}  // namespace

void write_file_atomic(const fs::path& path, std::string_view bytes) {
  const fs::path tmp = path.string() + unique_suffix();
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(path.string() + ": cannot open " + tmp.filename().string() + " for writing: " + std::strerror(errno));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;
      ::close(fd);
      fail(path, tmp, "write failed after " + std::to_string(done) + " of " + std::to_string(bytes.size()) + " bytes", err);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    fail(path, tmp, "fsync failed", err);
  }
  if (::close(fd) != 0) fail(path, tmp, "close failed", errno);
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail(path, tmp, "cannot rename the finished file into place", errno);
}

}  // namespace hoplan::io
