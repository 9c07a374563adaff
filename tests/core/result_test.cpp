#include "core/result.h"

#include <gtest/gtest.h>

#include "core/problem.h"

namespace omnilux {
namespace {

Result<int> parse_positive(int v) {
  if (v <= 0) return fail(ErrorCode::kInvalidArgument, "must be positive");
  return v;
}

TEST(Result, CarriesValueOrError) {
  const Result<int> good = parse_positive(3);
  ASSERT_TRUE(good.ok());
  EXPECT_EQ(*good, 3);

  const Result<int> bad = parse_positive(-1);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(bad.error().message, "must be positive");
}

TEST(Result, ValueOfAFailureThrowsItsError) {
  const Result<int> bad = parse_positive(0);
  try {
    (void)bad.value();
    FAIL() << "value() of a failure must throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
    EXPECT_STREQ(e.what(), "must be positive");
  }
}

TEST(Result, VoidStatus) {
  const Status ok;
  EXPECT_TRUE(ok.ok());
  const Status bad = fail(ErrorCode::kTimeout, "camera did not answer");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kTimeout);
  EXPECT_THROW(bad.value(), Error);
}

TEST(ErrorCode, ExitStatusSeparatesBadInputFromRuntimeFailure) {
  EXPECT_EQ(exit_status(ErrorCode::kInvalidInput), 2);
  EXPECT_EQ(exit_status(ErrorCode::kInvalidArgument), 2);
  EXPECT_EQ(exit_status(ErrorCode::kNotFound), 2);
  EXPECT_EQ(exit_status(ErrorCode::kTimeout), 1);
  EXPECT_EQ(exit_status(ErrorCode::kInternal), 1);
}

TEST(Problems, AppendPrefixesFieldPaths) {
  Problems out;
  append_problems(out, "cameras[1]", {{"gain", "must be positive"}, {"positions[0].tag", "bad"}, {"", "whole"}});
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0].field, "cameras[1].gain");
  EXPECT_EQ(out[1].field, "cameras[1].positions[0].tag");
  EXPECT_EQ(out[2].field, "cameras[1]");
}

}  // namespace
}  // namespace omnilux
