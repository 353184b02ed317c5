"""Host (x86-64/aarch64 Linux) backend: a shared library per model for the Python loader."""

from codegen.targets import STRICT

CC = "gcc"
OPT = ["-O2"]
#: Flags of the shared library the loader opens.
CFLAGS = [*STRICT, *OPT, "-fPIC"]
LDFLAGS = ["-shared", "-lm"]
