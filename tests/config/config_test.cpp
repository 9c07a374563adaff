#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "config/loader.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

const fs::path kSourceDir = OMNILUX_SOURCE_DIR;

// A small valid rig; tests break one line of it at a time. Line numbers below are
// the 1-based lines of this text.
constexpr const char* kValidRig = R"(# line 1
[daemon]
state_dir = "/tmp/omnilux"

[[cameras]]
name = "viewport"
role = "viewport"
driver = "replay"
device = "rec"

[[cameras]]
name = "fisheye"
role = "fisheye"
driver = "replay"
device = "rec"
exposures_us = [250.0, 1000.0, 4000.0]

[[cameras.positions]]
tag = "C1"
position_m = [-0.25, 0.3, 0.05]

[[cameras.positions]]
tag = "C2"
position_m = [0.25, 0.3, 0.05]
)";

// Replaces the whole line `line` (1-based) of `text` with `replacement`.
std::string replace_line(std::string text, int line, const std::string& replacement) {
  std::size_t begin = 0;
  for (int i = 1; i < line; ++i) begin = text.find('\n', begin) + 1;
  const std::size_t end = text.find('\n', begin);
  return text.replace(begin, end - begin, replacement);
}

// The diagnostic on `path`, or a failure listing all of them.
const config::Diagnostic* find_diagnostic(const ConfigLoad& load, const std::string& path) {
  for (const auto& d : load.diagnostics) {
    if (d.path == path) return &d;
  }
  ADD_FAILURE() << "no diagnostic on " << path << "; got:\n" << load.report();
  return nullptr;
}

TEST(Config, ValidRigParses) {
  const ConfigLoad load = parse_config(kValidRig, "rig.toml");
  ASSERT_TRUE(load.ok()) << load.report();
  const RigConfig& cfg = *load.config;
  ASSERT_EQ(cfg.cameras.size(), 2u);
  EXPECT_EQ(cfg.cameras[1].role, CameraRole::kFisheye);
  EXPECT_EQ(cfg.cameras[1].exposures_us, (std::vector<double>{250, 1000, 4000}));
  ASSERT_EQ(cfg.cameras[1].positions.size(), 2u);
  EXPECT_EQ(cfg.cameras[1].positions[1].position_m, (std::array<double, 3>{0.25, 0.3, 0.05}));
  // Defaults fill what the file leaves out.
  EXPECT_EQ(cfg.board.rows, BoardOptions{}.rows);
  EXPECT_EQ(cfg.daemon.http_listen, DaemonOptions{}.http_listen);
}

TEST(Config, EveryExampleParsesAndValidates) {
  int examples = 0;
  for (const auto& entry : fs::directory_iterator(kSourceDir / "config" / "examples")) {
    if (entry.path().extension() != ".toml") continue;
    ++examples;
    const ConfigLoad load = load_config_file(entry.path());
    EXPECT_TRUE(load.ok()) << entry.path() << ":\n" << load.report();
  }
  // lab-replay, lab-sim, lab-aravis, lab-v4l2, lab-libcamera.
  EXPECT_GE(examples, 5);
}

TEST(Config, SyntaxErrorNamesItsLine) {
  const ConfigLoad load = parse_config(replace_line(kValidRig, 13, "role = \"fisheye"), "rig.toml");
  ASSERT_EQ(load.diagnostics.size(), 1u) << load.report();
  EXPECT_EQ(load.diagnostics[0].where.line, 13);
  EXPECT_NE(load.diagnostics[0].format().find("rig.toml:13:"), std::string::npos);
  EXPECT_NE(load.diagnostics[0].message.find("syntax"), std::string::npos);
}

TEST(Config, WrongTypeNamesKeyAndLine) {
  const ConfigLoad load = parse_config(replace_line(kValidRig, 16, "exposures_us = \"fast\""), "rig.toml");
  const auto* d = find_diagnostic(load, "cameras[1].exposures_us");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 16);
  EXPECT_EQ(d->message, "must be an array of numbers");
  EXPECT_EQ(d->format(), "rig.toml:16:16: cameras[1].exposures_us: must be an array of numbers");
}

TEST(Config, OutOfRangeNamesKeyAndLine) {
  const ConfigLoad load = parse_config(std::string(kValidRig) + "\n[render]\ndome_frequency = 0\n", "rig.toml");
  const auto* d = find_diagnostic(load, "render.dome_frequency");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 27);
  EXPECT_NE(d->message.find("[1, 128]"), std::string::npos);
}

TEST(Config, APhotometricSensitivityIsThreePositiveNumbersOrNone) {
  for (const char* sensitivity : {"[1e-7, 0.0, 1e-7]", "[-1e-7, -1e-7, -1e-7]"}) {
    const ConfigLoad load =
        parse_config(std::string(kValidRig) + "\n[photometry]\nsensitivity = " + sensitivity + "\n", "rig.toml");
    const auto* d = find_diagnostic(load, "photometry.sensitivity");
    ASSERT_TRUE(d) << sensitivity;
    EXPECT_EQ(d->where.line, 27) << sensitivity;
    EXPECT_NE(d->message.find("all zero"), std::string::npos) << d->message;
  }
  // TOML's inf and nan are refused as they are read, whatever the key.
  for (const char* sensitivity : {"[1e-7, 1e-7, inf]", "[nan, 0.0, 0.0]"}) {
    const ConfigLoad load =
        parse_config(std::string(kValidRig) + "\n[photometry]\nsensitivity = " + sensitivity + "\n", "rig.toml");
    const auto* d = find_diagnostic(load, "photometry.sensitivity");
    ASSERT_TRUE(d) << sensitivity;
    EXPECT_NE(d->message.find("must be a finite number"), std::string::npos) << d->message;
  }
  for (const char* sensitivity : {"[0.0, 0.0, 0.0]", "[2.7e-7, 2.6e-7, 2.8e-7]"}) {
    const ConfigLoad load =
        parse_config(std::string(kValidRig) + "\n[photometry]\nsensitivity = " + sensitivity + "\n", "rig.toml");
    EXPECT_TRUE(load.ok()) << sensitivity << ": " << load.report();
  }
}

TEST(Config, AFisheyesGainCeilingIsAGainFromItsOwnTo80Db) {
  for (const char* gain : {"nan", "inf", "-1.0", "0.5", "1e300"}) {
    const ConfigLoad load =
        parse_config(replace_line(kValidRig, 13, std::string("role = \"fisheye\"\nmax_gain = ") + gain), "rig.toml");
    const auto* d = find_diagnostic(load, "cameras[1].max_gain");
    ASSERT_TRUE(d) << gain << ": " << load.report();
    EXPECT_EQ(d->where.line, 14) << gain;
  }
  for (const char* gain : {"0.0", "1.0", "16.0"}) {
    const ConfigLoad load =
        parse_config(replace_line(kValidRig, 13, std::string("role = \"fisheye\"\nmax_gain = ") + gain), "rig.toml");
    EXPECT_TRUE(load.ok()) << gain << ": " << load.report();
  }
}

TEST(Config, ATableExtentMustEncloseTheBoard) {
  for (const char* extent : {"[0.8, -0.3, -0.8, 0.6]", "[0.1, 0.1, 0.8, 0.6]"}) {
    const ConfigLoad load =
        parse_config(std::string(kValidRig) + "\n[render]\ntable_extent_m = " + extent + "\n", "rig.toml");
    const auto* d = find_diagnostic(load, "render.table_extent_m");
    ASSERT_TRUE(d) << extent;
    EXPECT_NE(d->message.find("around the board's origin"), std::string::npos) << d->message;
  }
  for (const char* extent : {"[0.0, 0.0, 0.0, 0.0]", "[-0.8, -0.3, 0.8, 0.6]"}) {
    const ConfigLoad load =
        parse_config(std::string(kValidRig) + "\n[render]\ntable_extent_m = " + extent + "\n", "rig.toml");
    EXPECT_TRUE(load.ok()) << extent << ": " << load.report();
  }
}

TEST(Config, RelightIsABooleanOnByDefault) {
  EXPECT_TRUE(parse_config(kValidRig, "rig.toml").config->render.relight);
  for (const bool on : {false, true}) {
    const ConfigLoad load = parse_config(std::string(kValidRig) + "\n[render]\nrelight = " + (on ? "true" : "false") + "\n",
                                         "rig.toml");
    ASSERT_TRUE(load.ok()) << load.report();
    EXPECT_EQ(load.config->render.relight, on);
  }
  for (const char* value : {"1", "\"yes\"", "[true]"}) {
    const ConfigLoad load = parse_config(std::string(kValidRig) + "\n[render]\nrelight = " + value + "\n", "rig.toml");
    const auto* d = find_diagnostic(load, "render.relight");
    ASSERT_TRUE(d) << value;
    EXPECT_EQ(d->where.line, 27) << value;
    EXPECT_EQ(d->format().rfind("rig.toml:27:", 0), 0U) << d->format();
    EXPECT_EQ(load.diagnostics.size(), 1U) << load.report();
  }
}

TEST(Config, UnknownKeySuggestsTheClosest) {
  const ConfigLoad load = parse_config(replace_line(kValidRig, 9, "devise = \"rec\""), "rig.toml");
  const auto* d = find_diagnostic(load, "cameras[0].devise");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 9);
  EXPECT_EQ(d->where.column, 1);
  EXPECT_EQ(d->message, "unknown key, did you mean 'device'?");
}

TEST(Config, UnknownSectionSuggestsTheClosest) {
  const ConfigLoad load = parse_config(std::string(kValidRig) + "\n[bord]\nrows = 9\n", "rig.toml");
  const auto* d = find_diagnostic(load, "bord");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 26);
  EXPECT_EQ(d->message, "unknown key, did you mean 'board'?");
}

TEST(Config, UnknownEnumValueSuggestsTheClosest) {
  const ConfigLoad load = parse_config(replace_line(kValidRig, 14, "driver = \"arvis\""), "rig.toml");
  const auto* d = find_diagnostic(load, "cameras[1].driver");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 14);
  EXPECT_NE(d->message.find("did you mean 'aravis'?"), std::string::npos);
}

TEST(Config, MissingRequiredKeyPointsAtItsTable) {
  const ConfigLoad load = parse_config(replace_line(kValidRig, 7, ""), "rig.toml");
  const auto* d = find_diagnostic(load, "cameras[0].role");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 5);  // the [[cameras]] header
  EXPECT_EQ(d->message, "required key is missing");
}

TEST(Config, DuplicateCameraName) {
  const ConfigLoad load = parse_config(replace_line(kValidRig, 12, "name = \"viewport\""), "rig.toml");
  const auto* d = find_diagnostic(load, "cameras[1].name");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 12);
  EXPECT_NE(d->message.find("already used by cameras[0]"), std::string::npos);
}

TEST(Config, BracketThatIsNotIncreasing) {
  const ConfigLoad load =
      parse_config(replace_line(kValidRig, 16, "exposures_us = [250.0, 4000.0, 1000.0]"), "rig.toml");
  const auto* d = find_diagnostic(load, "cameras[1].exposures_us");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->format(), "rig.toml:16:16: cameras[1].exposures_us: must be strictly increasing");
}

TEST(Config, FisheyeWithoutPositions) {
  std::string text = kValidRig;
  text.resize(text.find("[[cameras.positions]]"));
  const ConfigLoad load = parse_config(text, "rig.toml");
  const auto* d = find_diagnostic(load, "cameras[1].positions");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 11);  // the fisheye's [[cameras]] header
  EXPECT_NE(d->message.find("capture position"), std::string::npos);
}

TEST(Config, KeyThatDoesNotApplyToTheRole) {
  const ConfigLoad load = parse_config(replace_line(kValidRig, 9, "exposures_us = [1.0, 2.0]"), "rig.toml");
  const auto* d = find_diagnostic(load, "cameras[0].exposures_us");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 9);
  EXPECT_EQ(d->message, "only applies when role = \"fisheye\"");
}

TEST(Config, CentrePriorOfTheViewportOnly) {
  const ConfigLoad defaults = parse_config(kValidRig, "rig.toml");
  ASSERT_TRUE(defaults.ok()) << defaults.report();
  EXPECT_EQ(defaults.config->cameras[0].centre_prior, "estimated");

  const ConfigLoad load =
      parse_config(replace_line(kValidRig, 9, "centre_prior = \"sigma\"\ncentre_prior_px = 12.5"), "rig.toml");
  ASSERT_TRUE(load.ok()) << load.report();
  EXPECT_EQ(load.config->cameras[0].centre_prior, "sigma");
  EXPECT_EQ(load.config->cameras[0].centre_prior_px, 12.5);

  const ConfigLoad negative =
      parse_config(replace_line(kValidRig, 9, "centre_prior = \"sigma\"\ncentre_prior_px = -1.0"), "rig.toml");
  const auto* d = find_diagnostic(negative, "cameras[0].centre_prior_px");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 10);

  const ConfigLoad px_without_sigma = parse_config(replace_line(kValidRig, 9, "centre_prior_px = 5.0"), "rig.toml");
  d = find_diagnostic(px_without_sigma, "cameras[0].centre_prior_px");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->message, "applies only with centre_prior = \"sigma\"");

  const ConfigLoad unknown = parse_config(replace_line(kValidRig, 9, "centre_prior = \"fixed\""), "rig.toml");
  EXPECT_TRUE(find_diagnostic(unknown, "cameras[0].centre_prior"));

  const ConfigLoad on_fisheye = parse_config(replace_line(kValidRig, 16, "centre_prior_px = 5.0"), "rig.toml");
  d = find_diagnostic(on_fisheye, "cameras[1].centre_prior_px");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->message, "only applies when role = \"viewport\"");
}

TEST(Config, ReplayAndFaultTablesOfAReplayCamera) {
  const std::string text = std::string(kValidRig) +
                           "\n[cameras.replay]\nloop = true\n\n[cameras.faults]\ndelay_frame = 4\ndelay_ms = 250.0\n";
  const ConfigLoad load = parse_config(text, "rig.toml");
  ASSERT_TRUE(load.ok()) << load.report();
  const CameraOptions& fisheye = load.config->cameras[1];
  EXPECT_TRUE(fisheye.replay.loop);
  EXPECT_EQ(fisheye.faults.delay_frame, 4);
  EXPECT_EQ(fisheye.faults.delay_ms, 250.0);
  EXPECT_EQ(load.config->cameras[0].faults, FaultOptions{});

  const ConfigLoad no_delay = parse_config(replace_line(text, 31, "delay_ms = 0.0"), "rig.toml");
  const auto* d = find_diagnostic(no_delay, "cameras[1].faults.delay_ms");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->message, "set the delay of faults.delay_frame");

  const ConfigLoad on_sim = parse_config(replace_line(text, 14, "driver = \"sim\""), "rig.toml");
  d = find_diagnostic(on_sim, "cameras[1].faults");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->message, "only applies when driver = \"replay\"");
}

TEST(Config, ReportsEveryProblemAtOnce) {
  std::string text = replace_line(kValidRig, 9, "devise = \"rec\"");
  text = replace_line(text, 16, "exposures_us = \"fast\"");
  const ConfigLoad load = parse_config(text, "rig.toml");
  EXPECT_FALSE(load.ok());
  EXPECT_EQ(load.diagnostics.size(), 2u) << load.report();
}

TEST(Config, NonLoopbackListenerNeedsToken) {
  const ConfigLoad load =
      parse_config(replace_line(kValidRig, 3, "http_listen = \"0.0.0.0:8480\""), "rig.toml");
  const auto* d = find_diagnostic(load, "daemon.http_token");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->where.line, 2);  // not set in the file: the [daemon] header
  const ConfigLoad with_token = parse_config(
      replace_line(kValidRig, 3, "http_listen = \"0.0.0.0:8480\"\nhttp_token = \"s3cret\""), "rig.toml");
  EXPECT_TRUE(with_token.ok()) << with_token.report();
}

TEST(Config, HostPortParsing) {
  EXPECT_EQ(parse_host_port("127.0.0.1:8480")->port, 8480);
  EXPECT_EQ(parse_host_port("[::1]:80")->host, "::1");
  EXPECT_FALSE(parse_host_port("127.0.0.1"));
  EXPECT_FALSE(parse_host_port("host:0"));
  EXPECT_FALSE(parse_host_port("host:65536"));
  EXPECT_FALSE(parse_host_port("host:80x"));
  EXPECT_FALSE(parse_host_port("::1:80"));
  EXPECT_TRUE(is_loopback_host("127.0.0.2"));
  EXPECT_TRUE(is_loopback_host("localhost"));
  EXPECT_FALSE(is_loopback_host("192.168.1.2"));
}

TEST(Config, UnreadableFileIsOneDiagnostic) {
  const ConfigLoad load = load_config_file(kSourceDir / "does-not-exist.toml");
  ASSERT_EQ(load.diagnostics.size(), 1u);
  EXPECT_NE(load.report().find("cannot read"), std::string::npos);
  EXPECT_FALSE(load_config(kSourceDir / "does-not-exist.toml").ok());
}

TEST(Config, EffectiveConfigRoundTrips) {
  for (const auto& entry : fs::directory_iterator(kSourceDir / "config" / "examples")) {
    if (entry.path().extension() != ".toml") continue;
    const ConfigLoad first = load_config_file(entry.path());
    ASSERT_TRUE(first.ok()) << first.report();
    const std::string printed = to_toml(*first.config);
    const ConfigLoad second = parse_config(printed, "printed.toml");
    ASSERT_TRUE(second.ok()) << second.report() << "\n" << printed;
    EXPECT_EQ(*first.config, *second.config) << entry.path();
    EXPECT_EQ(to_toml(*second.config), printed);
  }
}

TEST(Config, EffectiveConfigFillsDefaultsAndOmitsInapplicableKeys) {
  const ConfigLoad load = parse_config(kValidRig, "rig.toml");
  ASSERT_TRUE(load.ok());
  const std::string printed = to_toml(*load.config);
  EXPECT_NE(printed.find("[board]\npattern = \"symmetric_circles\"\nrows = 9\n"), std::string::npos) << printed;
  EXPECT_NE(printed.find("[[cameras.positions]]\ntag = \"C2\""), std::string::npos) << printed;
  // The viewport camera has no bracket, so its effective config does not show one.
  const std::string viewport = printed.substr(0, printed.find("name = \"fisheye\""));
  EXPECT_EQ(viewport.find("exposures_us"), std::string::npos) << viewport;
}

TEST(Config, NumbersKeepFullPrecisionThroughThePrinter) {
  RigConfig cfg = *parse_config(kValidRig, "rig.toml").config;
  cfg.map.stereo_angle_tol_deg = 0.1 + 0.2;  // not representable in short decimal
  cfg.cameras[1].positions[0].position_m = {1e-17, -3.0, 345.67890123456789};
  const ConfigLoad again = parse_config(to_toml(cfg), "printed.toml");
  ASSERT_TRUE(again.ok()) << again.report();
  EXPECT_EQ(*again.config, cfg);
}

TEST(Config, RelativePathsResolveAgainstTheConfigFolder) {
  EXPECT_EQ(resolve_config_path("/etc/omnilux/rig.toml", "viewport.json"), fs::path("/etc/omnilux/viewport.json"));
  EXPECT_EQ(resolve_config_path("/etc/omnilux/rig.toml", "/abs/x.json"), fs::path("/abs/x.json"));
  EXPECT_EQ(resolve_config_path("config/examples/a.toml", "../../build/r"), fs::path("build/r"));
}

TEST(Config, WithResolvedPathsMakesFilePathsAbsoluteAndLeavesDeviceNamesAlone) {
  const ConfigLoad load = parse_config(std::string(kValidRig) + R"(
[[outputs]]
kind = "files"
dir = "out"

[[outputs]]
kind = "http"
)", "rig.toml");
  ASSERT_TRUE(load.ok()) << load.report();
  RigConfig cfg = *load.config;
  cfg.cameras[0].intrinsics_file = "viewport.json";
  cfg.cameras[1].driver = DriverKind::kAravis;
  cfg.cameras[1].device = "Basler-1234";  // a device id, not a path
  const RigConfig r = with_resolved_paths(cfg, "/etc/omnilux/rig.toml");
  EXPECT_EQ(r.daemon.state_dir, "/tmp/omnilux");  // absolute already
  EXPECT_EQ(r.cameras[0].device, "/etc/omnilux/rec");
  EXPECT_EQ(r.cameras[0].intrinsics_file, "/etc/omnilux/viewport.json");
  EXPECT_EQ(r.cameras[1].device, "Basler-1234");
  EXPECT_EQ(r.outputs[0].dir, "/etc/omnilux/out");
  EXPECT_EQ(r.outputs[1].dir, cfg.outputs[1].dir);  // not a files output: untouched
  EXPECT_TRUE(fs::path(with_resolved_paths(cfg, "rig.toml").cameras[0].device).is_absolute());
}

}  // namespace
}  // namespace omnilux
