#include "core/atomic_file.h"

#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

namespace omnilux {
namespace {

namespace fs = std::filesystem;

class AtomicFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("omnilux_atomic_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static std::string read(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  std::size_t entries() const {
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()));
  }

  fs::path dir_;
};

TEST_F(AtomicFile, WritesAndReplacesLeavingNoTemporary) {
  const fs::path file = dir_ / "state.json";
  ASSERT_TRUE(write_file_atomically(file, std::string_view("first")).ok());
  EXPECT_EQ(read(file), "first");
  ASSERT_TRUE(write_file_atomically(file, std::string_view("second, longer")).ok());
  EXPECT_EQ(read(file), "second, longer");
  EXPECT_EQ(entries(), 1U);
}

TEST_F(AtomicFile, EmptyContentIsAFileOfZeroBytes) {
  const fs::path file = dir_ / "empty";
  ASSERT_TRUE(write_file_atomically(file, std::string_view()).ok());
  EXPECT_TRUE(fs::exists(file));
  EXPECT_EQ(fs::file_size(file), 0U);
}

TEST_F(AtomicFile, AFailedWriteKeepsTheOldContentAndNamesTheFile) {
  const fs::path file = dir_ / "keep";
  ASSERT_TRUE(write_file_atomically(file, std::string_view("old")).ok());
  // A folder where the destination is: the rename must fail, and the temporary go.
  const fs::path blocked = dir_ / "blocked";
  fs::create_directories(blocked / "child");
  const Status s = write_file_atomically(blocked, std::string_view("new"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kIo);
  EXPECT_NE(s.error().message.find("blocked"), std::string::npos) << s.error().message;
  EXPECT_EQ(read(file), "old");
  EXPECT_EQ(entries(), 2U);  // "keep" and "blocked", no temporary
}

TEST_F(AtomicFile, AMissingFolderFailsWithIo) {
  const Status s = write_file_atomically(dir_ / "absent" / "file", std::string_view("x"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kIo);
}

TEST_F(AtomicFile, RenameDurablyMovesAFolderIntoPlace) {
  const fs::path staging = dir_ / ".staging";
  fs::create_directories(staging / "sub");
  ASSERT_TRUE(write_file_atomically(staging / "sub" / "a", std::string_view("a")).ok());
  ASSERT_TRUE(fsync_tree(staging).ok());
  ASSERT_TRUE(rename_durably(staging, dir_ / "final").ok());
  EXPECT_EQ(read(dir_ / "final" / "sub" / "a"), "a");
  EXPECT_FALSE(fs::exists(staging));
}

TEST_F(AtomicFile, FsyncOfAMissingPathFails) {
  EXPECT_FALSE(fsync_path(dir_ / "nothing").ok());
  EXPECT_FALSE(fsync_tree(dir_ / "nothing").ok());
}

}  // namespace
}  // namespace omnilux
