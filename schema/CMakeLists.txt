# The schema engine: a table of keys bound to a struct's fields, from which TOML is read
# (every problem with its file, line and key), printed back and documented.
omnilux_library(schema
  SOURCES
    schema.cpp
  PUBLIC_LINKS
    omnilux::core tomlplusplus::tomlplusplus)
