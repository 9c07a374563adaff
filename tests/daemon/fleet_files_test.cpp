// The fleet's files (deploy/): the Grafana dashboard and the Prometheus rules query only
// metrics and labels the daemon exports, and the rules pass promtool (check and unit
// tests) where Debian's prometheus package is installed.
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "runtime/status.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

const fs::path kDeploy = fs::path(OMNILUX_SOURCE_DIR) / "deploy";

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// Metric name -> the label keys its samples carry, from the exposition of a snapshot
// with one camera and one files output (every labelled family then has a sample).
std::map<std::string, std::set<std::string>> exported_metrics() {
  StatusSnapshot s;
  CameraWorkerStatus camera;
  camera.name = "viewport";
  s.cameras.push_back(camera);
  FilesOutputStatus files;
  files.dir = "/var/lib/omnilux/out";
  s.files.push_back(files);
  const std::string text = status_prometheus(s);

  std::map<std::string, std::set<std::string>> out;
  const std::regex type_line(R"(^# TYPE (\w+) (\w+)$)");
  const std::regex sample_line(R"(^(\w+)(\{([^}]*)\})? )");
  const std::regex label(R"((\w+)=")");
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    std::smatch m;
    if (std::regex_match(line, m, type_line)) {
      out[m[1]];
      if (m[2] == "histogram") {
        for (const char* suffix : {"_bucket", "_sum", "_count"}) out[m[1].str() + suffix];
      }
    } else if (std::regex_search(line, m, sample_line)) {
      std::set<std::string>& keys = out[m[1]];
      const std::string labels = m[3];
      for (std::sregex_iterator it(labels.begin(), labels.end(), label), end; it != end; ++it) keys.insert((*it)[1]);
    }
  }
  return out;
}

// Every omnilux_ selector of a PromQL expression: the name and the label keys it matches on.
std::vector<std::pair<std::string, std::set<std::string>>> selectors(const std::string& expr) {
  std::vector<std::pair<std::string, std::set<std::string>>> out;
  const std::regex selector(R"((omnilux_\w+)(\{([^}]*)\})?)");
  const std::regex matcher(R"((\w+)\s*(=~|!~|!=|=))");
  for (std::sregex_iterator it(expr.begin(), expr.end(), selector), end; it != end; ++it) {
    std::set<std::string> keys;
    const std::string inside = (*it)[3];
    for (std::sregex_iterator m(inside.begin(), inside.end(), matcher); m != end; ++m) keys.insert((*m)[1]);
    out.emplace_back((*it)[1], keys);
  }
  return out;
}

// Labels Prometheus adds to every scraped series, and the histogram's bucket bound.
bool scrape_label(const std::string& key) { return key == "instance" || key == "job" || key == "le"; }

void expect_exported(const std::string& where, const std::string& expr,
                     const std::map<std::string, std::set<std::string>>& exported) {
  const auto found = selectors(expr);
  for (const auto& [name, keys] : found) {
    const auto metric = exported.find(name);
    if (metric == exported.end()) {
      ADD_FAILURE() << where << ": " << name << " is not a metric the daemon exports (in: " << expr << ")";
      continue;
    }
    for (const std::string& key : keys) {
      if (!scrape_label(key) && !metric->second.count(key)) {
        ADD_FAILURE() << where << ": " << name << " has no label '" << key << "' (in: " << expr << ")";
      }
    }
  }
}

TEST(FleetFiles, TheDashboardQueriesOnlyExportedMetricsAndLabels) {
  const auto exported = exported_metrics();
  ASSERT_TRUE(exported.count("omnilux_camera_stale"));  // the snapshot's labelled families are read
  const nlohmann::json dashboard = nlohmann::json::parse(read_text(kDeploy / "grafana" / "omnilux-rigs.json"));
  ASSERT_TRUE(dashboard.contains("panels"));
  // The rig picker every query filters on.
  bool has_instance_variable = false;
  for (const auto& v : dashboard.at("templating").at("list")) has_instance_variable |= v.at("name") == "instance";
  EXPECT_TRUE(has_instance_variable);

  int queries = 0;
  for (const auto& panel : dashboard.at("panels")) {
    const std::string title = panel.at("title");
    ASSERT_FALSE(panel.at("targets").empty()) << title;
    for (const auto& target : panel.at("targets")) {
      const std::string expr = target.at("expr");
      EXPECT_FALSE(selectors(expr).empty()) << title << ": " << expr;
      EXPECT_NE(expr.find("instance=~\"$instance\""), std::string::npos) << title << ": " << expr;
      expect_exported("dashboard panel '" + title + "'", expr, exported);
      ++queries;
    }
  }
  EXPECT_GT(queries, 0);
}

TEST(FleetFiles, TheAlertRulesQueryOnlyExportedMetricsAndLabels) {
  const auto exported = exported_metrics();
  const std::string rules = read_text(kDeploy / "prometheus" / "omnilux.rules.yml");
  ASSERT_FALSE(rules.empty());
  // An expression is the text after "expr:" up to the next key of the rule (a folded
  // block spans lines).
  const std::regex expr_block(R"(expr:\s*>?\s*([\s\S]*?)\n\s*(for|labels):)");
  int alerts = 0;
  for (std::sregex_iterator it(rules.begin(), rules.end(), expr_block), end; it != end; ++it) {
    expect_exported("omnilux.rules.yml", (*it)[1], exported);
    ++alerts;
  }
  // Down, stale, disconnected, no map, old map, failing builds, drops, latency.
  constexpr int kAlertCount = 8;
  EXPECT_EQ(alerts, kAlertCount);
}

// promtool's exit status and output, run in `dir`.
std::pair<int, std::string> promtool(const fs::path& dir, const std::string& args) {
  const std::string command = "cd '" + dir.string() + "' && promtool " + args + " 2>&1";
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return {-1, "popen failed"};
  std::string output;
  char buffer[512];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) output += buffer;
  const int status = ::pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, output};
}

bool promtool_installed() { return std::system("command -v promtool > /dev/null 2>&1") == 0; }

TEST(FleetFiles, TheRulesPassPromtoolCheckAndTheirUnitTests) {
  if (!promtool_installed()) GTEST_SKIP() << "promtool (Debian's prometheus package) is not installed";
  const fs::path dir = kDeploy / "prometheus";
  const auto [check_status, check_output] = promtool(dir, "check rules omnilux.rules.yml");
  EXPECT_EQ(check_status, 0) << check_output;
  const auto [test_status, test_output] = promtool(dir, "test rules omnilux.rules.test.yml");
  EXPECT_EQ(test_status, 0) << test_output;
  const auto [config_status, config_output] = promtool(dir, "check config --syntax-only prometheus.example.yml");
  EXPECT_EQ(config_status, 0) << config_output;
}

}  // namespace
}  // namespace omnilux
