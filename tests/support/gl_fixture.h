#pragma once
// The GL context the GL tests share. A test that needs GL and cannot open a context
// FAILS, with the reason (it never skips): the suite's own install script provides
// Mesa llvmpipe everywhere, so a missing context is a real breakage, in CI above all.
#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "host/gl/runtime.h"
#include "host/ops/device.h"

namespace hoplan::testing {

// Opens the process-wide test runtime once (HOPLAN_GL / HOPLAN_GL_DEVICE respected).
// Returns nullptr and records the reason when nothing opens.
gl::Runtime* shared_runtime(std::string* reason = nullptr);
// The same runtime as a compute device for ops (valid once shared_runtime succeeded).
ops::ComputeDevice shared_gl_device();

// Use at the top of a GL test: fails the test (fatal) when no context opened.
#define HOPLAN_REQUIRE_GL(rt)                                                              \
  std::string hoplan_gl_reason_;                                                           \
  ::hoplan::gl::Runtime* rt = ::hoplan::testing::shared_runtime(&hoplan_gl_reason_);        \
  if (!rt) {                                                                               \
    FAIL() << "no GL context opened (GL tests fail rather than skip; CI="                  \
           << (std::getenv("CI") ? std::getenv("CI") : "unset") << "):\n" << hoplan_gl_reason_; \
  }

}  // namespace hoplan::testing
