#include "runtime/state_store.h"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include "core/atomic_file.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

class StateStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("omnilux_state_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static std::function<Status(const fs::path&)> writes(const std::string& text) {
    return [text](const fs::path& d) { return write_file_atomically(d / "map.txt", text); };
  }
  static std::string read(const fs::path& p) {
    std::ifstream in(p);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  static Result<std::string> load_text(const StateGeneration& g) {
    const std::string text = read(g.dir / "map.txt");
    if (text.rfind("good", 0) != 0) return fail(ErrorCode::kInvalidInput, "not a good map");
    return text;
  }

  fs::path dir_;
};

TEST_F(StateStoreTest, SavesGenerationsNewestFirstKeepingTwo) {
  StateStore store(dir_, 2);
  ASSERT_TRUE(store.prepare().ok());
  EXPECT_TRUE(store.generations().empty());
  for (int i = 1; i <= 3; ++i) {
    auto g = store.save(writes("good " + std::to_string(i)), {{"i", i}});
    ASSERT_TRUE(g.ok()) << g.error().message;
    EXPECT_EQ(g->number, static_cast<std::uint64_t>(i));
  }
  const auto all = store.generations();
  ASSERT_EQ(all.size(), 2U);
  EXPECT_EQ(all[0].number, 3U);
  EXPECT_EQ(all[1].number, 2U);
  EXPECT_EQ(all[0].meta["i"], 3);
  EXPECT_GT(all[0].saved_unix_ms, 0);
  EXPECT_EQ(read(all[0].dir / "map.txt"), "good 3");
}

TEST_F(StateStoreTest, AFailingWriterLeavesNoTrace) {
  StateStore store(dir_);
  ASSERT_TRUE(store.save(writes("good 1")).ok());
  auto failed = store.save([](const fs::path& d) -> Status {
    std::ofstream(d / "half-written") << "x";
    return fail(ErrorCode::kIo, "disk full");
  });
  ASSERT_FALSE(failed.ok());
  EXPECT_EQ(failed.error().message, "disk full");
  const auto all = store.generations();
  ASSERT_EQ(all.size(), 1U);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_ / "generations"), fs::directory_iterator()), 1);
}

TEST_F(StateStoreTest, AnUnfinishedSaveFromACrashIsIgnoredAndCleanedUp) {
  StateStore store(dir_);
  ASSERT_TRUE(store.save(writes("good 1")).ok());
  // What a crash between writing and renaming leaves.
  fs::create_directories(dir_ / "generations" / ".staging-000002-999");
  std::ofstream(dir_ / "generations" / ".staging-000002-999" / "map.txt") << "partial";
  ASSERT_EQ(store.generations().size(), 1U);
  ASSERT_TRUE(store.prepare().ok());
  EXPECT_FALSE(fs::exists(dir_ / "generations" / ".staging-000002-999"));
}

TEST_F(StateStoreTest, LoadFallsBackToTheOlderGenerationWhenTheNewestIsBad) {
  StateStore store(dir_, 3);
  ASSERT_TRUE(store.save(writes("good old")).ok());
  ASSERT_TRUE(store.save(writes("corrupt")).ok());
  std::vector<std::string> rejected;
  const Result<std::string> loaded = load_newest<std::string>(store, load_text, &rejected);
  ASSERT_TRUE(loaded.ok());
  EXPECT_EQ(*loaded, "good old");
  ASSERT_EQ(rejected.size(), 1U);
  EXPECT_NE(rejected[0].find("000002"), std::string::npos);
}

TEST_F(StateStoreTest, LoadOfNothingIsNotFoundAndOfOnlyBadOnesIsInvalid) {
  StateStore store(dir_);
  ASSERT_TRUE(store.prepare().ok());
  auto none = load_newest<std::string>(store, load_text);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.error().code, ErrorCode::kNotFound);
  ASSERT_TRUE(store.save(writes("corrupt")).ok());
  auto bad = load_newest<std::string>(store, load_text);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidInput);
}

TEST_F(StateStoreTest, StateDirectoryFromSystemdWins) {
  ::setenv("STATE_DIRECTORY", "/var/lib/omnilux:/var/lib/other", 1);
  EXPECT_EQ(StateStore::choose_dir("/configured"), fs::path("/var/lib/omnilux"));
  ::unsetenv("STATE_DIRECTORY");
  EXPECT_EQ(StateStore::choose_dir("/configured"), fs::path("/configured"));
}

TEST_F(StateStoreTest, PrepareFailsWithIoWhereNoFolderCanBe) {
  fs::create_directories(dir_);
  std::ofstream(dir_ / "file") << "x";
  StateStore store(dir_ / "file" / "state");
  const Status s = store.prepare();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kIo);
}

TEST_F(StateStoreTest, OneLockPerFolderNamingTheHolder) {
  Result<StateLock> first = StateLock::acquire(dir_);
  ASSERT_TRUE(first.ok()) << first.error().message;
  const Result<StateLock> second = StateLock::acquire(dir_);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.error().code, ErrorCode::kInvalidInput);
  EXPECT_NE(second.error().message.find(dir_.string()), std::string::npos) << second.error().message;
  EXPECT_NE(second.error().message.find("(pid " + std::to_string(::getpid()) + ")"), std::string::npos)
      << second.error().message;
  EXPECT_EQ(second.error().message.find('\n'), std::string::npos);
  { StateLock released = std::move(first).value(); }
  EXPECT_TRUE(StateLock::acquire(dir_).ok());
}

// A generation's state.json that cannot be trusted: the generation is listed with the
// problem naming the file and the field, and loading passes it over without calling the
// loader.
TEST_F(StateStoreTest, ADamagedManifestIsNamedAndPassedOver) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"{\"generation\": 2, \"saved_un", "not valid JSON"},
      {"", "not valid JSON"},
      {"\x01\x7f garbage", "not valid JSON"},
      {"[1, 2]", "not a JSON object"},
      {"{\"generation\": \"2\", \"saved_unix_ms\": 1}", "generation"},
      {"{\"generation\": 7, \"saved_unix_ms\": 1}", "generation"},
      {"{\"generation\": 2, \"saved_unix_ms\": \"soon\"}", "saved_unix_ms"},
      {"{\"generation\": 2, \"saved_unix_ms\": -5}", "saved_unix_ms"},
      {"{\"generation\": 2, \"saved_unix_ms\": 1e300}", "saved_unix_ms"},
      {"{\"generation\": 2, \"saved_unix_ms\": 1, \"meta\": 3}", "meta"},
      {"a folder", "not a regular file"},
  };
  for (const auto& [text, field] : cases) {
    SCOPED_TRACE(text);
    fs::remove_all(dir_);
    StateStore store(dir_, 3);
    ASSERT_TRUE(store.save(writes("good old")).ok());
    ASSERT_TRUE(store.save(writes("good new")).ok());
    const fs::path manifest = dir_ / "generations" / "000002" / "state.json";
    fs::remove(manifest);
    if (text == "a folder") {
      fs::create_directories(manifest);
    } else {
      std::ofstream(manifest, std::ios::binary) << text;
    }
    const auto all = store.generations();
    ASSERT_EQ(all.size(), 2U);
    EXPECT_NE(all[0].problem.find(manifest.string() + ": "), std::string::npos) << all[0].problem;
    EXPECT_NE(all[0].problem.find(field), std::string::npos) << all[0].problem;
    EXPECT_TRUE(all[1].problem.empty()) << all[1].problem;
    std::vector<std::string> rejected;
    const Result<std::string> loaded = load_newest<std::string>(store, load_text, &rejected);
    ASSERT_TRUE(loaded.ok());
    EXPECT_EQ(*loaded, "good old");
    ASSERT_EQ(rejected.size(), 1U);
    EXPECT_NE(rejected[0].find("state.json"), std::string::npos) << rejected[0];
  }
}

}  // namespace
}  // namespace omnilux
