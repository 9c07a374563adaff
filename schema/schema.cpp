#include "schema/schema.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "core/checks.h"

namespace omnilux::config {

std::string Diagnostic::format() const {
  std::string out = file + ":" + std::to_string(where.line) + ":" + std::to_string(where.column) + ": ";
  if (!path.empty()) out += path + ": ";
  return out + message;
}

void Reader::report(const std::string& path, Location where, std::string message) {
  diagnostics_.push_back({file_, where, path, std::move(message)});
}

Location Reader::locate(const std::string& path) const {
  std::string p = path;
  while (!p.empty()) {
    if (auto it = positions_.find(p); it != positions_.end()) return it->second;
    const auto cut = p.find_last_of(".[");
    if (cut == std::string::npos) break;
    p.resize(cut);
  }
  if (auto it = positions_.find(""); it != positions_.end()) return it->second;
  return {1, 1};
}

Location location_of(const toml::source_region& region) {
  return {static_cast<int>(region.begin.line), static_cast<int>(region.begin.column)};
}

void Emitter::header(const std::string& text) {
  if (!text_.empty()) text_ += '\n';
  text_ += text + '\n';
}

void Emitter::assign(const std::string& key, const std::string& literal) { text_ += key + " = " + literal + '\n'; }

std::string join_path(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

std::string quoted_list(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i) out += ", ";
    out += "\"" + names[i] + "\"";
  }
  return out;
}

std::string toml_string_literal(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          static const char* hex = "0123456789ABCDEF";
          out += "\\u00";
          out += hex[(c >> 4) & 0xF];
          out += hex[c & 0xF];
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string toml_number_literal(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  // Shortest representation that reads back to the same double.
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  std::string out(buf, ec == std::errc() ? end : buf);
  if (out.find_first_of(".eEn") == std::string::npos) out += ".0";  // keep it a TOML float
  return out;
}

std::optional<bool> Codec<bool>::read(const toml::node& n, std::string& why) {
  if (const auto* b = n.as_boolean()) return b->get();
  why = "must be true or false";
  return std::nullopt;
}

std::optional<int> Codec<int>::read(const toml::node& n, std::string& why) {
  const auto* i = n.as_integer();
  if (!i) {
    why = "must be an integer";
    return std::nullopt;
  }
  const std::int64_t v = i->get();
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
    why = "is out of range for an integer";
    return std::nullopt;
  }
  return static_cast<int>(v);
}

std::optional<double> Codec<double>::read(const toml::node& n, std::string& why) {
  if (const auto* f = n.as_floating_point()) {
    // TOML spells nan and inf; no key of a config or a scene means either.
    if (std::isfinite(f->get())) return f->get();
    why = "must be a finite number, is " + check::format_number(f->get());
    return std::nullopt;
  }
  if (const auto* i = n.as_integer()) return static_cast<double>(i->get());
  why = "must be a number";
  return std::nullopt;
}

std::optional<std::string> Codec<std::string>::read(const toml::node& n, std::string& why) {
  if (const auto* s = n.as_string()) return s->get();
  why = "must be a string";
  return std::nullopt;
}

namespace {

std::optional<std::vector<double>> read_numbers(const toml::node& n, std::string& why, const std::string& what) {
  const auto* a = n.as_array();
  if (!a) {
    why = "must be " + what;
    return std::nullopt;
  }
  std::vector<double> out;
  out.reserve(a->size());
  for (const toml::node& item : *a) {
    std::string element_why;
    auto v = Codec<double>::read(item, element_why);
    if (!v) {
      why = "must be " + what + " (element " + std::to_string(out.size()) + " " + element_why + ")";
      return std::nullopt;
    }
    out.push_back(*v);
  }
  return out;
}

}  // namespace

std::optional<std::vector<double>> Codec<std::vector<double>>::read(const toml::node& n, std::string& why) {
  return read_numbers(n, why, "an array of numbers");
}

std::string Codec<std::vector<double>>::write(const std::vector<double>& v) { return write_numbers(v.data(), v.size()); }

std::optional<std::vector<double>> read_fixed_numbers(const toml::node& n, std::size_t count, std::string& why) {
  const std::string what = "an array of " + std::to_string(count) + " numbers";
  auto v = read_numbers(n, why, what);
  if (v && v->size() != count) {
    why = "must be " + what + ", not " + std::to_string(v->size());
    return std::nullopt;
  }
  return v;
}

std::string write_numbers(const double* values, std::size_t count) {
  std::string out = "[";
  for (std::size_t i = 0; i < count; ++i) {
    if (i) out += ", ";
    out += toml_number_literal(values[i]);
  }
  return out + "]";
}

std::string format_diagnostics(const std::vector<Diagnostic>& diagnostics) {
  std::string out;
  for (const Diagnostic& d : diagnostics) out += d.format() + "\n";
  return out;
}

Failure diagnostics_failure(const std::vector<Diagnostic>& diagnostics) {
  std::string report = format_diagnostics(diagnostics);
  if (!report.empty()) report.pop_back();
  return fail(ErrorCode::kInvalidInput, std::move(report));
}

std::optional<std::string> read_text_file(const std::filesystem::path& file, const std::string& what,
                                          std::vector<Diagnostic>& diagnostics) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    diagnostics.push_back({file.string(), {0, 0}, "", "cannot read the " + what});
    return std::nullopt;
  }
  std::ostringstream text;
  text << in.rdbuf();
  return std::move(text).str();
}

std::optional<toml::table> parse_toml(std::string_view text, const std::string& file_name,
                                      std::vector<Diagnostic>& diagnostics) {
  try {
    return toml::parse(text, file_name);
  } catch (const toml::parse_error& e) {
    diagnostics.push_back({file_name, location_of(e.source()), "", "TOML syntax error: " + std::string(e.description())});
    return std::nullopt;
  }
}

void report_problems(const Reader& reader, const Problems& problems, std::vector<Diagnostic>& diagnostics) {
  for (const Problem& p : problems) diagnostics.push_back({reader.file(), reader.locate(p.field), p.field, p.message});
}

void sort_in_file_order(std::vector<Diagnostic>& diagnostics, std::size_t first) {
  std::stable_sort(diagnostics.begin() + static_cast<std::ptrdiff_t>(first), diagnostics.end(),
                   [](const Diagnostic& a, const Diagnostic& b) {
                     return std::pair(a.where.line, a.where.column) < std::pair(b.where.line, b.where.column);
                   });
}

std::string reference_markdown(const std::vector<DocRow>& rows) {
  std::string out = "| key | type | default | meaning |\n|---|---|---|---|\n";
  for (const DocRow& row : rows) {
    out += "| `" + row.key + "` | " + row.type + " | `" + row.default_value + "` | " + row.doc + " |\n";
  }
  return out;
}

}  // namespace omnilux::config
