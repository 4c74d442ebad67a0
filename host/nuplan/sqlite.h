#pragma once
// A thin RAII layer over SQLite whose every error names the file and what failed.
#include <sqlite3.h>

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace hoplan::nuplan {

class DataError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Database;

class Statement {
 public:
  Statement(const Database& db, const std::string& sql);
  Statement(Statement&& o) noexcept : db_(o.db_), stmt_(o.stmt_), sql_(std::move(o.sql_)) { o.stmt_ = nullptr; }
  Statement(const Statement&) = delete;
  ~Statement();

  Statement& bind(int i, std::int64_t v);
  Statement& bind(int i, double v);
  Statement& bind(int i, const std::string& text);
  Statement& bind_blob(int i, const void* data, int size);
  Statement& bind_null(int i);
  bool step();  // true while a row is available
  void reset();

  bool is_null(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
  // Stored as a number (REAL or INTEGER): a TEXT 'nan' in a REAL column would read as 0.0.
  bool is_number(int col) const {
    const int t = sqlite3_column_type(stmt_, col);
    return t == SQLITE_FLOAT || t == SQLITE_INTEGER;
  }
  std::int64_t int64(int col) const { return sqlite3_column_int64(stmt_, col); }
  double real(int col) const { return sqlite3_column_double(stmt_, col); }
  std::string text(int col) const;
  std::vector<unsigned char> blob(int col) const;
  std::optional<double> optional_real(int col) const;
  std::optional<std::int64_t> optional_int64(int col) const;

 private:
  const Database* db_;
  sqlite3_stmt* stmt_ = nullptr;
  std::string sql_;
};

class Database {
 public:
  enum class Mode { ReadOnly, Create };
  Database(const std::string& path, Mode mode);
  Database(const Database&) = delete;
  ~Database();

  void exec(const std::string& sql) const;
  Statement prepare(const std::string& sql) const { return Statement(*this, sql); }
  bool has_table(const std::string& name) const;
  // Throws naming the file, table and column if any listed column is missing.
  void require_columns(const std::string& table, const std::vector<std::string>& columns) const;
  const std::string& path() const { return path_; }
  sqlite3* handle() const { return db_; }
  [[noreturn]] void fail(const std::string& what) const;

 private:
  std::string path_;
  sqlite3* db_ = nullptr;
};

// nuPlan tokens: 8-byte blobs shown as 16 lowercase hex characters.
std::string token_hex(const std::vector<unsigned char>& blob);
std::vector<unsigned char> token_blob(const std::string& hex);  // throws on a bad token

}  // namespace hoplan::nuplan
