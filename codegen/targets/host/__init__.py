"""Host (x86-64/aarch64 Linux) backend: a shared library per model for the Python loader."""

CC = "gcc"
CFLAGS = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC"]
LDFLAGS = ["-shared", "-lm"]
