// A declarative description of how a TOML table maps onto a plain Options struct.
//
// One Schema per struct lists its keys once; from that list come the reader (with the
// file position of every key, type errors and did-you-mean for unknown keys), the
// writer of the effective configuration, and the rows of the config reference. The
// modules' structs stay free of TOML; range and consistency checks stay in their
// validate(). read_document() is the whole read of a file: rig configs and scene files
// both go through it.
#pragma once

#include <algorithm>
#include <array>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <toml++/toml.h>

#include "core/enum_names.h"
#include "core/problem.h"
#include "core/result.h"
#include "core/strings.h"

namespace omnilux::config {

struct Location {
  int line = 0;
  int column = 0;
};

// One problem of a config file: "rig.toml:12:5: cameras[1].exposures_us: must be ...".
struct Diagnostic {
  std::string file;
  Location where;
  std::string path;
  std::string message;

  std::string format() const;
};

// State of one read: where each key path was found, and what is wrong.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  void remember(const std::string& path, Location where) { positions_.emplace(path, where); }
  void report(const std::string& path, Location where, std::string message);
  // Reports at the recorded position of `path`, or of its nearest recorded parent.
  void report(const std::string& path, std::string message) { report(path, locate(path), std::move(message)); }
  Location locate(const std::string& path) const;

  const std::string& file() const { return file_; }
  const std::vector<Diagnostic>& diagnostics() const { return diagnostics_; }

 private:
  std::string file_;
  std::map<std::string, Location> positions_;
  std::vector<Diagnostic> diagnostics_;
};

Location location_of(const toml::source_region& region);

// Writes TOML text: "key = value" lines and [table] / [[array]] headers.
class Emitter {
 public:
  void header(const std::string& text);
  void assign(const std::string& key, const std::string& literal);
  const std::string& text() const { return text_; }

 private:
  std::string text_;
};

// One row of the config reference.
struct DocRow {
  std::string key;      // "cameras[].exposures_us"
  std::string type;     // "array of numbers"
  std::string default_value;
  std::string doc;
};

std::string toml_string_literal(const std::string& s);
std::string toml_number_literal(double v);

// How a C++ value type reads from and writes to a TOML node.
template <class V>
struct Codec;

template <>
struct Codec<bool> {
  static constexpr const char* kType = "boolean";
  static std::optional<bool> read(const toml::node& n, std::string& why);
  static std::string write(bool v) { return v ? "true" : "false"; }
};

template <>
struct Codec<int> {
  static constexpr const char* kType = "integer";
  static std::optional<int> read(const toml::node& n, std::string& why);
  static std::string write(int v) { return std::to_string(v); }
};

template <>
struct Codec<double> {
  static constexpr const char* kType = "number";
  static std::optional<double> read(const toml::node& n, std::string& why);
  static std::string write(double v) { return toml_number_literal(v); }
};

template <>
struct Codec<std::string> {
  static constexpr const char* kType = "string";
  static std::optional<std::string> read(const toml::node& n, std::string& why);
  static std::string write(const std::string& v) { return toml_string_literal(v); }
};

template <>
struct Codec<std::vector<double>> {
  static constexpr const char* kType = "array of numbers";
  static std::optional<std::vector<double>> read(const toml::node& n, std::string& why);
  static std::string write(const std::vector<double>& v);
};

std::optional<std::vector<double>> read_fixed_numbers(const toml::node& n, std::size_t count, std::string& why);
std::string write_numbers(const double* values, std::size_t count);

template <std::size_t N>
struct Codec<std::array<double, N>> {
  static inline const std::string kType = "array of " + std::to_string(N) + " numbers";
  static std::optional<std::array<double, N>> read(const toml::node& n, std::string& why) {
    auto v = read_fixed_numbers(n, N, why);
    if (!v) return std::nullopt;
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) out[i] = (*v)[i];
    return out;
  }
  static std::string write(const std::array<double, N>& v) { return write_numbers(v.data(), N); }
};

std::string join_path(const std::string& parent, const std::string& key);
std::string quoted_list(const std::vector<std::string>& names);

template <class T>
class Schema {
 public:
  enum class Kind { kValue, kTable, kTableArray };

  struct Field {
    std::string key;
    Kind kind = Kind::kValue;
    bool required = false;
    std::function<bool(const T&)> applies;  // empty: always applies
    std::string applies_note;               // e.g. role = "fisheye"
    std::function<bool(const T&)> is_set;   // optional keys: written only when set
    // Reads the node into the struct, reporting type errors under `path`.
    std::function<void(T&, const toml::node&, const std::string& path, Reader&)> read;
    // Value fields: the literal. Tables: writes headers and keys under `toml_path`.
    std::function<std::string(const T&)> literal;
    std::function<void(const T&, const std::string& toml_path, Emitter&)> write_nested;
    std::function<void(const std::string& prefix, std::vector<DocRow>&)> document;
  };

  // A value key bound to a member (or, through `get`, to a nested member).
  template <class V, class Get>
  Schema& value_at(std::string key, Get get, std::string doc) {
    Field f;
    f.key = key;
    f.read = [get, key](T& out, const toml::node& n, const std::string& path, Reader& r) {
      std::string why;
      if (auto v = Codec<V>::read(n, why)) get(out) = std::move(*v);
      else r.report(path, location_of(n.source()), why);
    };
    f.literal = [get](const T& in) { return Codec<V>::write(get(in)); };
    f.document = [this_key = key, doc, get](const std::string& prefix, std::vector<DocRow>& rows) {
      const T defaults{};
      rows.push_back({join_path(prefix, this_key), Codec<V>::kType, Codec<V>::write(get(defaults)), doc});
    };
    fields_.push_back(std::move(f));
    return *this;
  }

  template <class V>
  Schema& value(V T::*member, std::string key, std::string doc) {
    return value_at<V>(std::move(key), [member](auto& t) -> auto& { return t.*member; }, std::move(doc));
  }

  // A key that may be left out (std::nullopt), e.g. one of several alternatives that
  // validate() chooses between; the effective configuration writes it only when set.
  template <class V>
  Schema& optional_value(std::optional<V> T::*member, std::string key, std::string doc) {
    Field f;
    f.key = key;
    f.read = [member](T& out, const toml::node& n, const std::string& path, Reader& r) {
      std::string why;
      if (auto v = Codec<V>::read(n, why)) out.*member = std::move(*v);
      else r.report(path, location_of(n.source()), why);
    };
    f.literal = [member](const T& in) { return Codec<V>::write((in.*member).value()); };
    f.is_set = [member](const T& in) { return (in.*member).has_value(); };
    f.document = [key, doc](const std::string& prefix, std::vector<DocRow>& rows) {
      rows.push_back({join_path(prefix, key), Codec<V>::kType, "none", doc});
    };
    fields_.push_back(std::move(f));
    return *this;
  }

  // A string key that names one of an enumeration's values.
  template <class E, class Get>
  Schema& choice_at(std::string key, Get get, std::vector<std::pair<std::string, E>> names, std::string doc) {
    std::vector<std::string> words;
    for (const auto& [w, e] : names) words.push_back(w);
    auto name_of = [names](E e) {
      for (const auto& [w, v] : names) {
        if (v == e) return w;
      }
      return std::string("?");
    };
    Field f;
    f.key = key;
    f.read = [get, names, words](T& out, const toml::node& n, const std::string& path, Reader& r) {
      const auto* s = n.as_string();
      if (!s) {
        r.report(path, location_of(n.source()), "must be one of " + quoted_list(words));
        return;
      }
      for (const auto& [w, e] : names) {
        if (w == s->get()) {
          get(out) = e;
          return;
        }
      }
      r.report(path, location_of(n.source()),
               "\"" + s->get() + "\" is not one of " + quoted_list(words) + did_you_mean(s->get(), words));
    };
    f.literal = [get, name_of](const T& in) { return toml_string_literal(name_of(get(in))); };
    f.document = [key, doc, get, name_of, words](const std::string& prefix, std::vector<DocRow>& rows) {
      const T defaults{};
      rows.push_back({join_path(prefix, key), "one of " + quoted_list(words),
                      toml_string_literal(name_of(get(defaults))), doc});
    };
    fields_.push_back(std::move(f));
    return *this;
  }

  template <class E>
  Schema& choice(E T::*member, std::string key, std::vector<std::pair<std::string, E>> names, std::string doc) {
    return choice_at<E>(std::move(key), [member](auto& t) -> auto& { return t.*member; }, std::move(names),
                        std::move(doc));
  }

  template <class E, std::size_t N>
  Schema& choice(E T::*member, std::string key, const EnumNames<E, N>& names, std::string doc) {
    return choice(member, std::move(key), name_choices(names), std::move(doc));
  }

  // A string key whose values are given by name only (stored as the string itself).
  Schema& word(std::string T::*member, std::string key, std::vector<std::string> words, std::string doc) {
    std::vector<std::pair<std::string, std::string>> names;
    for (const auto& w : words) names.emplace_back(w, w);
    return choice_at<std::string>(std::move(key), [member](auto& t) -> auto& { return t.*member; },
                                  std::move(names), std::move(doc));
  }

  // A sub-table, e.g. [daemon] of the root.
  template <class C>
  Schema& table(C T::*member, std::string key, const Schema<C>& sub, std::string doc) {
    Field f;
    f.key = key;
    f.kind = Kind::kTable;
    f.read = [member, &sub](T& out, const toml::node& n, const std::string& path, Reader& r) {
      const auto* t = n.as_table();
      if (!t) {
        r.report(path, location_of(n.source()), "must be a table");
        return;
      }
      sub.read_table(out.*member, *t, path, r);
    };
    f.write_nested = [member, &sub](const T& in, const std::string& toml_path, Emitter& e) {
      e.header("[" + toml_path + "]");
      sub.write_table(in.*member, toml_path, e);
    };
    f.document = [key, doc, &sub](const std::string& prefix, std::vector<DocRow>& rows) {
      (void)doc;
      sub.document(join_path(prefix, key), rows);
    };
    fields_.push_back(std::move(f));
    return *this;
  }

  // An array of tables, e.g. [[cameras]].
  template <class C>
  Schema& table_array(std::vector<C> T::*member, std::string key, const Schema<C>& sub, std::string doc) {
    Field f;
    f.key = key;
    f.kind = Kind::kTableArray;
    f.read = [member, &sub](T& out, const toml::node& n, const std::string& path, Reader& r) {
      const auto* a = n.as_array();
      if (!a) {
        r.report(path, location_of(n.source()), "must be an array of tables ([[" + path + "]])");
        return;
      }
      auto& items = out.*member;
      items.clear();
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string item_path = path + "[" + std::to_string(i) + "]";
        const auto* t = a->get(i)->as_table();
        if (!t) {
          r.report(item_path, location_of(a->get(i)->source()), "must be a table");
          continue;
        }
        C item{};
        sub.read_table(item, *t, item_path, r);
        items.push_back(std::move(item));
      }
    };
    f.write_nested = [member, &sub](const T& in, const std::string& toml_path, Emitter& e) {
      for (const C& item : in.*member) {
        e.header("[[" + toml_path + "]]");
        sub.write_table(item, toml_path, e);
      }
    };
    f.document = [key, doc, &sub](const std::string& prefix, std::vector<DocRow>& rows) {
      rows.push_back({join_path(prefix, key) + "[]", "array of tables", "[]", doc});
      sub.document(join_path(prefix, key) + "[]", rows);
    };
    fields_.push_back(std::move(f));
    return *this;
  }

  // Marks the last key as required.
  Schema& required() {
    fields_.back().required = true;
    auto doc = fields_.back().document;
    fields_.back().document = [doc](const std::string& prefix, std::vector<DocRow>& rows) {
      doc(prefix, rows);
      rows.back().default_value = "required";
    };
    return *this;
  }

  // Marks the last key as meaningful only when `applies` holds; setting it otherwise is
  // an error, and the effective configuration leaves it out.
  Schema& only_if(std::function<bool(const T&)> applies, std::string note) {
    fields_.back().applies = std::move(applies);
    fields_.back().applies_note = note;
    auto doc = fields_.back().document;
    fields_.back().document = [doc, note](const std::string& prefix, std::vector<DocRow>& rows) {
      const std::size_t first = rows.size();
      doc(prefix, rows);
      // A table documents one row per key: the condition holds for each of them.
      for (std::size_t i = first; i < rows.size(); ++i) rows[i].doc += " Only when " + note + ".";
    };
    return *this;
  }

  void read_table(T& out, const toml::table& table, const std::string& path, Reader& r) const {
    r.remember(path, location_of(table.source()));
    std::vector<const Field*> present;
    for (const auto& [key, node] : table) {
      const std::string name(key.str());
      const std::string child = join_path(path, name);
      const Field* f = find(name);
      if (!f) {
        r.report(child, location_of(key.source()), "unknown key" + did_you_mean(name, keys()));
        continue;
      }
      r.remember(child, location_of(node.source()));
      f->read(out, node, child, r);
      present.push_back(f);
    }
    for (const Field& f : fields_) {
      const bool is_present = std::find(present.begin(), present.end(), &f) != present.end();
      const std::string child = join_path(path, f.key);
      if (f.required && !is_present) {
        r.report(child, location_of(table.source()), "required key is missing");
      }
      if (is_present && f.applies && !f.applies(out)) {
        r.report(child, "only applies when " + f.applies_note);
      }
    }
  }

  void write_table(const T& in, const std::string& toml_path, Emitter& e) const {
    for (const Field& f : fields_) {
      if (f.kind == Kind::kValue && (!f.applies || f.applies(in)) && (!f.is_set || f.is_set(in))) {
        e.assign(f.key, f.literal(in));
      }
    }
    for (const Field& f : fields_) {
      if (f.kind != Kind::kValue && (!f.applies || f.applies(in))) f.write_nested(in, join_path(toml_path, f.key), e);
    }
  }

  void document(const std::string& prefix, std::vector<DocRow>& rows) const {
    for (const Field& f : fields_) f.document(prefix, rows);
  }

  std::vector<std::string> keys() const {
    std::vector<std::string> out;
    for (const Field& f : fields_) out.push_back(f.key);
    return out;
  }

 private:
  const Field* find(const std::string& key) const {
    for (const Field& f : fields_) {
      if (f.key == key) return &f;
    }
    return nullptr;
  }

  std::vector<Field> fields_;
};

// One line per diagnostic, each ending in a newline.
std::string format_diagnostics(const std::vector<Diagnostic>& diagnostics);
// kInvalidInput with every diagnostic, one per line: a failed load as a Result.
Failure diagnostics_failure(const std::vector<Diagnostic>& diagnostics);

// The whole file; when it cannot be read, nullopt and one diagnostic "cannot read the
// `what`".
std::optional<std::string> read_text_file(const std::filesystem::path& file, const std::string& what,
                                          std::vector<Diagnostic>& diagnostics);

// The steps of read_document() that do not depend on T.
std::optional<toml::table> parse_toml(std::string_view text, const std::string& file_name,
                                      std::vector<Diagnostic>& diagnostics);
void report_problems(const Reader& reader, const Problems& problems, std::vector<Diagnostic>& diagnostics);
// Stable sort by line and column of diagnostics[first..].
void sort_in_file_order(std::vector<Diagnostic>& diagnostics, std::size_t first);

// Parses TOML text and reads it through `schema` into a T that starts from T{} (keys the
// text leaves out keep T's defaults). Syntax and type errors, unknown and missing keys,
// then, on well-typed values only, T::validate()'s problems at their keys' positions:
// every one is appended to `diagnostics`, those of this document in file order. The
// value when there were none.
template <class T>
std::optional<T> read_document(const Schema<T>& schema, std::string_view text, const std::string& file_name,
                               std::vector<Diagnostic>& diagnostics) {
  const std::size_t first = diagnostics.size();
  std::optional<toml::table> root = parse_toml(text, file_name, diagnostics);
  if (!root) return std::nullopt;
  Reader reader(file_name);
  reader.remember("", {1, 1});
  T value{};
  schema.read_table(value, *root, "", reader);
  diagnostics.insert(diagnostics.end(), reader.diagnostics().begin(), reader.diagnostics().end());
  // Range and consistency checks only make sense on well-typed values.
  if (diagnostics.size() == first) report_problems(reader, value.validate(), diagnostics);
  sort_in_file_order(diagnostics, first);
  if (diagnostics.size() != first) return std::nullopt;
  return value;
}

// The reference rows as docs/reference.md's Markdown table.
std::string reference_markdown(const std::vector<DocRow>& rows);

}  // namespace omnilux::config
