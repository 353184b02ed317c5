"""Cortex-M4F (hard float) backend: static library, deploy folder and QEMU mps2-an386 runs."""

from codegen.targets import STRICT

CC = "arm-none-eabi-gcc"
ARCH = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
#: ``-ffp-contract=fast``: a product and the sum it feeds become one fused multiply-add (``vfma``/``vfms``
#: on the FPU; GCC's default in its GNU dialects, off under ``-std=c99``). Every kernel's inner products
#: are such pairs: one instruction and one rounding fewer each (the biped's warm tick: 138,920 -> 120,600
#: instructions, median of 400 replayed ticks).
CFLAGS = [*STRICT, "-O2", "-ffp-contract=fast", "-ffunction-sections", "-fdata-sections", *ARCH]
#: The deploy folder's app (its Makefile, and run-target's build of it) also times the QP solver's
#: parts with the port's cycle counter (rg_qp.h, RG_QP_CLOCK); the static library (build.py) is built
#: without, so a caller links no counter it did not ask for.
APP_CFLAGS = [*CFLAGS, "-DRG_QP_CLOCK=rg_port_cycles"]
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
