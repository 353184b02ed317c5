"""Cortex-M4F (hard float) backend: static library, deploy folder and QEMU mps2-an386 runs."""

from codegen.targets import STRICT

CC = "arm-none-eabi-gcc"
ARCH = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
CFLAGS = [*STRICT, "-O2", "-ffunction-sections", "-fdata-sections", *ARCH]
LDFLAGS = [*ARCH, "-nostartfiles", "-Wl,--gc-sections", "--specs=nosys.specs"]
QEMU = "qemu-system-arm"
MACHINE = "mps2-an386"
#: Semihosting output, and ``-icount shift=0``: one virtual nanosecond per instruction;
#: ``sleep=off`` lets virtual time jump over idle (``wfi``) periods instead of waiting them out.
QEMU_ARGS = [
    "-M",
    MACHINE,
    "-nographic",
    "-monitor",
    "none",
    "-serial",
    "none",
    "-semihosting",
    "-icount",
    "shift=0,sleep=off",
]
