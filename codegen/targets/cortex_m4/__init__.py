"""Cortex-M4F (hard float) backend: static library, deploy folder and QEMU mps2-an386 runs."""

CC = "arm-none-eabi-gcc"
ARCH = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
CFLAGS = [
    "-std=c99",
    "-pedantic",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-O2",
    "-ffunction-sections",
    "-fdata-sections",
    *ARCH,
]
QEMU = "qemu-system-arm"
MACHINE = "mps2-an386"
