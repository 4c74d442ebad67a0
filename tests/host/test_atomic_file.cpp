// io::write_file_atomic: all of the file or none of it, and an error naming the path.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "host/io/atomic_file.h"

namespace hoplan::io {
namespace {
namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("hoplan_atomic_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

int entries(const fs::path& d) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(d)) ++n;
  return n;
}

TEST(AtomicFile, WritesTheWholeFileAndNothingElse) {
  const fs::path d = fresh_dir("whole");
  fs::create_directories(d / "sub");
  write_file_atomic(d / "sub" / "a.json", "{\"x\": 1}\n");
  EXPECT_EQ(slurp(d / "sub" / "a.json"), "{\"x\": 1}\n");
  write_file_atomic(d / "sub" / "a.json", std::string(100000, 'z'));
  EXPECT_EQ(slurp(d / "sub" / "a.json"), std::string(100000, 'z'));
  EXPECT_EQ(entries(d / "sub"), 1);  // no temporary left behind
  fs::remove_all(d);
}

TEST(AtomicFile, AFileWhereTheDirectoryShouldBeIsOneClearError) {
  const fs::path d = fresh_dir("notdir");
  std::ofstream(d / "scenarios") << "a regular file";
  try {
    write_file_atomic(d / "scenarios" / "x.json", "{}");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find((d / "scenarios" / "x.json").string()), std::string::npos) << e.what();
  }
  fs::remove_all(d);
}

TEST(AtomicFile, AMissingDirectoryIsNotCreated) {
  EXPECT_THROW(write_file_atomic("/nonexistent-hoplan-dir/x.json", "{}"), std::runtime_error);
  EXPECT_FALSE(fs::exists("/nonexistent-hoplan-dir"));
}

// A file-size limit stands in for a full disk: the write fails, the old contents stay,
// no temporary is left, and the error says how far it got.
TEST(AtomicFile, AFailedWriteLeavesTheOldFile) {
  const fs::path d = fresh_dir("limit");
  write_file_atomic(d / "r.json", "old");
  struct rlimit old {};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &old), 0);
  auto* previous = std::signal(SIGXFSZ, SIG_IGN);
  struct rlimit small = old;
  small.rlim_cur = 4096;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string message;
  try {
    write_file_atomic(d / "r.json", std::string(20000, 'n'));
  } catch (const std::runtime_error& e) {
    message = e.what();
  }
  setrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, previous);
  EXPECT_NE(message.find("r.json: write failed after 4096 of 20000 bytes"), std::string::npos) << message;
  EXPECT_EQ(slurp(d / "r.json"), "old");
  EXPECT_EQ(entries(d), 1);
  fs::remove_all(d);
}

// Writers of one path at once never share a temporary: each finishes, one wins whole.
TEST(AtomicFile, ConcurrentWritersOfOnePathDoNotCollide) {
  const fs::path d = fresh_dir("race");
  std::vector<std::thread> threads;
  std::atomic<int> errors{0};
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < 50; ++i) {
        try {
          write_file_atomic(d / "run.json", std::string(1000 + t, static_cast<char>('a' + t)));
        } catch (...) {
          ++errors;
        }
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(errors.load(), 0);
  const std::string s = slurp(d / "run.json");
  ASSERT_GE(s.size(), 1000u);
  EXPECT_EQ(s, std::string(s.size(), s[0]));
  EXPECT_EQ(entries(d), 1);
  fs::remove_all(d);
}

}  // namespace
}  // namespace hoplan::io
