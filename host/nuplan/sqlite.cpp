#include "host/nuplan/sqlite.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace hoplan::nuplan {

Database::Database(const std::string& path, Mode mode) : path_(path) {
  if (mode == Mode::ReadOnly && !std::filesystem::is_regular_file(path))
    throw DataError(path + ": no such file");
  // A connection is used by one thread at a time: no per-call locking.
  const int flags = SQLITE_OPEN_NOMUTEX | (mode == Mode::ReadOnly ? SQLITE_OPEN_READONLY : (SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE));
  if (sqlite3_open_v2(path.c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw DataError(path + ": cannot open: " + msg);
  }
  // A file that is not SQLite (or is truncated) fails on the first read: do it now.
  try {
    exec("SELECT count(*) FROM sqlite_master");
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  }
}

Database::~Database() { sqlite3_close(db_); }

void Database::fail(const std::string& what) const {
  throw DataError(path_ + ": " + what + ": " + sqlite3_errmsg(db_));
}

void Database::exec(const std::string& sql) const {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    throw DataError(path_ + ": " + msg + " (in: " + sql.substr(0, 80) + ")");
  }
}

bool Database::has_table(const std::string& name) const {
  Statement s(*this, "SELECT 1 FROM sqlite_master WHERE type='table' AND name=?");
  s.bind(1, name);
  return s.step();
}

void Database::require_columns(const std::string& table, const std::vector<std::string>& columns) const {
  if (!has_table(table)) throw DataError(path_ + ": missing table '" + table + "'");
  std::vector<std::string> have;
  Statement s(*this, "PRAGMA table_info(" + table + ")");
  while (s.step()) have.push_back(s.text(1));
  for (const std::string& c : columns)
    if (std::find(have.begin(), have.end(), c) == have.end())
      throw DataError(path_ + ": table '" + table + "' has no column '" + c + "'");
}

Statement::Statement(const Database& db, const std::string& sql) : db_(&db), sql_(sql) {
  if (sqlite3_prepare_v2(db.handle(), sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK)
    db.fail("cannot prepare '" + sql.substr(0, 80) + "'");
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

Statement& Statement::bind(int i, std::int64_t v) {
  if (sqlite3_bind_int64(stmt_, i, v) != SQLITE_OK) db_->fail("bind");
  return *this;
}
Statement& Statement::bind(int i, double v) {
  if (sqlite3_bind_double(stmt_, i, v) != SQLITE_OK) db_->fail("bind");
  return *this;
}
Statement& Statement::bind(int i, const std::string& t) {
  if (sqlite3_bind_text(stmt_, i, t.data(), static_cast<int>(t.size()), SQLITE_TRANSIENT) != SQLITE_OK) db_->fail("bind");
  return *this;
}
Statement& Statement::bind_blob(int i, const void* data, int size) {
  if (sqlite3_bind_blob(stmt_, i, data, size, SQLITE_TRANSIENT) != SQLITE_OK) db_->fail("bind");
  return *this;
}
Statement& Statement::bind_null(int i) {
  if (sqlite3_bind_null(stmt_, i) != SQLITE_OK) db_->fail("bind");
  return *this;
}

bool Statement::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  db_->fail("query '" + sql_.substr(0, 80) + "' failed");
}

void Statement::reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

std::string Statement::text(int col) const {
  const auto* p = sqlite3_column_text(stmt_, col);
  return p ? std::string(reinterpret_cast<const char*>(p), static_cast<size_t>(sqlite3_column_bytes(stmt_, col))) : std::string();
}

std::vector<unsigned char> Statement::blob(int col) const {
  const auto* p = static_cast<const unsigned char*>(sqlite3_column_blob(stmt_, col));
  const int n = sqlite3_column_bytes(stmt_, col);
  return p ? std::vector<unsigned char>(p, p + n) : std::vector<unsigned char>();
}

std::optional<double> Statement::optional_real(int col) const {
  if (is_null(col)) return std::nullopt;
  const double v = real(col);
  if (std::isnan(v)) return std::nullopt;
  return v;
}

std::optional<std::int64_t> Statement::optional_int64(int col) const {
  if (is_null(col)) return std::nullopt;
  return int64(col);
}

std::string token_hex(const std::vector<unsigned char>& blob) {
  static const char* digits = "0123456789abcdef";
  std::string s;
  s.reserve(blob.size() * 2);
  for (unsigned char b : blob) s += digits[b >> 4], s += digits[b & 15];
  return s;
}

std::vector<unsigned char> token_blob(const std::string& hex) {
  if (hex.size() != 16) throw DataError("token '" + hex + "': expected 16 hex characters, got " + std::to_string(hex.size()));
  std::vector<unsigned char> out(8);
  for (size_t i = 0; i < 8; ++i) {
    auto nib = [&](char c) -> int {
      if (c >= '0' && c <= '9') return c - '0';
      if (c >= 'a' && c <= 'f') return c - 'a' + 10;
      if (c >= 'A' && c <= 'F') return c - 'A' + 10;
      throw DataError("token '" + hex + "': not hexadecimal");
    };
    out[i] = static_cast<unsigned char>(nib(hex[2 * i]) * 16 + nib(hex[2 * i + 1]));
  }
  return out;
}

}  // namespace hoplan::nuplan
