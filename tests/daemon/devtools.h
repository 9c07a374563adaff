// Headless Chromium for tests, driven over the Chrome DevTools Protocol: the browser as
// a child process on a free debugging port, one page target over its WebSocket
// (Boost.Beast), commands answered in order (events in between are skipped).
#pragma once

#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "tests/daemon/child_process.h"
#include "tests/daemon/runtime_fakes.h"

namespace omnilux::testing {

// The path of the browser's binary on PATH (Debian's chromium package), or none.
inline std::optional<std::string> chromium_binary() {
  const char* path = std::getenv("PATH");
  const std::string dirs = path ? path : "/usr/bin:/bin";
  for (const char* name : {"chromium", "chromium-browser", "google-chrome"}) {
    for (std::size_t start = 0; start <= dirs.size();) {
      const std::size_t end = std::min(dirs.find(':', start), dirs.size());
      const std::filesystem::path candidate = std::filesystem::path(dirs.substr(start, end - start)) / name;
      if (::access(candidate.c_str(), X_OK) == 0) return candidate.string();
      start = end + 1;
    }
  }
  return std::nullopt;
}

// Standard base64 (the DevTools screenshot's encoding).
inline std::vector<unsigned char> base64_decode(const std::string& text) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::vector<unsigned char> out;
  unsigned bits = 0;
  int count = 0;
  for (char c : text) {
    const int v = value(c);
    if (v < 0) continue;  // padding and line breaks
    bits = (bits << 6) | static_cast<unsigned>(v);
    count += 6;
    if (count >= 8) {
      count -= 8;
      out.push_back(static_cast<unsigned char>((bits >> count) & 0xFF));
    }
  }
  return out;
}

class DevToolsPage {
 public:
  // How long one command may take to be answered.
  static constexpr std::chrono::seconds kCommandTimeout{30};

  DevToolsPage(int port, const std::string& path) : ws_(io_) {
    boost::asio::ip::tcp::resolver resolver(io_);
    boost::asio::connect(ws_.next_layer(), resolver.resolve("127.0.0.1", std::to_string(port)));
    timeval tv{};
    tv.tv_sec = kCommandTimeout.count();
    ::setsockopt(ws_.next_layer().native_handle(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    ws_.read_message_max(64 << 20);  // screenshots
    ws_.handshake("127.0.0.1:" + std::to_string(port), path);
  }

  // The command's "result"; throws with the protocol's error.
  nlohmann::json call(const std::string& method, const nlohmann::json& params = nlohmann::json::object()) {
    const int id = ++next_id_;
    ws_.write(boost::asio::buffer(nlohmann::json{{"id", id}, {"method", method}, {"params", params}}.dump()));
    for (;;) {
      boost::beast::flat_buffer buffer;
      ws_.read(buffer);
      const nlohmann::json message = nlohmann::json::parse(boost::beast::buffers_to_string(buffer.data()));
      if (!message.contains("id") || message["id"] != id) continue;  // an event, or another answer
      if (message.contains("error")) throw std::runtime_error(method + ": " + message["error"].dump());
      return message["result"];
    }
  }

  // The value of a JavaScript expression in the page (promises awaited).
  nlohmann::json evaluate(const std::string& expression) {
    const nlohmann::json r =
        call("Runtime.evaluate", {{"expression", expression}, {"returnByValue", true}, {"awaitPromise", true}});
    if (r.contains("exceptionDetails")) throw std::runtime_error(expression + ": " + r["exceptionDetails"].dump());
    return r["result"].value("value", nlohmann::json());
  }

 private:
  boost::asio::io_context io_;
  boost::beast::websocket::stream<boost::asio::ip::tcp::socket> ws_;
  int next_id_ = 0;
};

// Headless Chromium with its own profile in `dir`, on a debugging port it picks.
class HeadlessBrowser {
 public:
  HeadlessBrowser(const std::string& binary, const std::filesystem::path& dir) : dir_(dir) {
    std::filesystem::create_directories(dir_ / "profile");
    process_ = std::make_unique<Process>(
        std::vector<std::string>{binary, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
                                 "--disable-extensions", "--window-size=1280,1600", "--remote-debugging-port=0",
                                 "--user-data-dir=" + (dir_ / "profile").string(), "about:blank"},
        dir_ / "chromium.log");
  }
  ~HeadlessBrowser() {
    if (process_) process_->signal(SIGKILL);
  }

  // The page target's client, once the browser listens; none if it never does.
  std::unique_ptr<DevToolsPage> page() {
    const std::filesystem::path port_file = dir_ / "profile" / "DevToolsActivePort";
    int port = 0;
    // The browser writes its port once it listens: a cold start takes seconds.
    constexpr std::chrono::seconds kStartTimeout{60};
    if (!eventually(
            [&] {
              std::ifstream in(port_file);
              return static_cast<bool>(in >> port) && port > 0;
            },
            kStartTimeout)) {
      return nullptr;
    }
    httplib::Client client("127.0.0.1", port);
    std::string path;
    if (!eventually(
            [&] {
              auto list = client.Get("/json/list");
              if (!list || list->status != 200) return false;
              for (const auto& target : nlohmann::json::parse(list->body)) {
                if (target.value("type", "") != "page" || target.value("url", "") != "about:blank") continue;
                const std::string ws = target.value("webSocketDebuggerUrl", "");
                path = ws.substr(ws.find("/devtools/"));
                return true;
              }
              return false;
            },
            kStartTimeout)) {
      return nullptr;
    }
    return std::make_unique<DevToolsPage>(port, path);
  }

 private:
  std::filesystem::path dir_;
  std::unique_ptr<Process> process_;
};

}  // namespace omnilux::testing
