"""Build backends: one folder per target with its configuration and templates."""

#: The language and warning flags every C build of roughgen uses, on every target.
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
