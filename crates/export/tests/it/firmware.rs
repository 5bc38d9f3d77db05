//! The sources of the test firmware that runs the generated crate on QEMU's `mps2-an386`
//! (Cortex-M4F) for `bare_metal.rs`: its linker script and its `main.rs`, with `@NAME@`
//! placeholders the test fills in.

/// The firmware's linker script: QEMU's `mps2-an386` has 4 MiB of SSRAM for code at
/// `0x0000_0000` and 4 MiB at `0x2000_0000` for data (the stack grows down from its top).
pub const LINK_X: &str = r#"MEMORY
{
  CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
  RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(__reset)
__stack_top = ORIGIN(RAM) + LENGTH(RAM);
SECTIONS
{
  .vector_table ORIGIN(CODE) : { KEEP(*(.vector_table)) } > CODE
  .text : { *(.text .text.*) } > CODE
  .rodata : ALIGN(4) { *(.rodata .rodata.*) . = ALIGN(4); } > CODE
  .ARM.exidx : { *(.ARM.exidx .ARM.exidx.*) } > CODE
  .data : ALIGN(4) { __sdata = .; *(.data .data.*) . = ALIGN(4); __edata = .; } > RAM AT > CODE
  __sidata = LOADADDR(.data);
  .bss (NOLOAD) : ALIGN(4) { __sbss = .; *(.bss .bss.*) *(COMMON) . = ALIGN(4); __ebss = .; } > RAM
}
"#;

/// The firmware; `@LO@`, `@HI@`, `@NSTEP@` and `@NSELECT@` are filled in per certificate.
pub const FIRMWARE: &str = r#"//! Test firmware for QEMU mps2-an386 (Cortex-M4F): runs the generated controller on
//! pseudo-random cases and prints them over ARM semihosting.
#![no_std]
#![no_main]

use core::arch::{asm, global_asm};
use playsafe_controller::{self as ps, tables};

// The vector table (initial stack pointer, reset, 14 exception handlers) and the reset
// handler: enable CP10/CP11 (the FPU) before any Rust code runs, copy .data, zero .bss.
global_asm!(
    ".section .vector_table, \"a\", %progbits",
    ".global __vectors",
    "__vectors:",
    ".word __stack_top",
    ".word __reset",
    ".rept 14",
    ".word __fault",
    ".endr",
    ".section .text.__reset, \"ax\", %progbits",
    ".global __reset",
    ".type __reset, %function",
    ".thumb_func",
    "__reset:",
    "ldr r0, =0xE000ED88",
    "ldr r1, [r0]",
    "orr r1, r1, #0xF00000",
    "str r1, [r0]",
    "dsb",
    "isb",
    "ldr r0, =__sdata",
    "ldr r1, =__edata",
    "ldr r2, =__sidata",
    "1:",
    "cmp r0, r1",
    "bhs 2f",
    "ldr r3, [r2], #4",
    "str r3, [r0], #4",
    "b 1b",
    "2:",
    "ldr r0, =__sbss",
    "ldr r1, =__ebss",
    "movs r2, #0",
    "3:",
    "cmp r0, r1",
    "bhs 4f",
    "str r2, [r0], #4",
    "b 3b",
    "4:",
    "bl firmware_main",
    "b __fault",
    ".ltorg",
    ".global __fault",
    ".type __fault, %function",
    ".thumb_func",
    "__fault:",
    "bl firmware_fault",
);

const SYS_WRITE0: usize = 0x04;
const SYS_EXIT: usize = 0x18;
const ADP_STOPPED_APPLICATION_EXIT: usize = 0x20026;
const ADP_STOPPED_RUNTIME_ERROR_UNKNOWN: usize = 0x20023;

fn semihost(op: usize, arg: usize) -> usize {
    let r: usize;
    // SAFETY: the semihosting call reads at most the NUL-terminated buffer `arg` points to.
    unsafe {
        asm!("bkpt 0xAB", inout("r0") op => r, in("r1") arg, options(nostack));
    }
    r
}

fn exit(reason: usize) -> ! {
    loop {
        semihost(SYS_EXIT, reason);
    }
}

struct Line {
    buf: [u8; 1024],
    len: usize,
}

impl Line {
    fn new() -> Line {
        Line { buf: [0; 1024], len: 0 }
    }
    fn str(&mut self, s: &str) -> &mut Line {
        for &b in s.as_bytes() {
            if self.len < self.buf.len() - 2 {
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
        self
    }
    fn hex(&mut self, v: u64) -> &mut Line {
        let mut d = [0u8; 17];
        d[0] = b' ';
        for i in 0..16 {
            d[16 - i] = b"0123456789abcdef"[((v >> (4 * i)) & 0xF) as usize];
        }
        self.str(core::str::from_utf8(&d).unwrap_or(" ?"))
    }
    fn f(&mut self, v: f64) -> &mut Line {
        self.hex(v.to_bits())
    }
    /// Prints the line (with a newline) and empties it.
    fn put(&mut self) {
        self.buf[self.len] = b'\n';
        self.buf[self.len + 1] = 0;
        semihost(SYS_WRITE0, self.buf.as_ptr() as usize);
        self.len = 0;
    }
}

/// xorshift64*.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
    /// Uniform in [-1, 1).
    fn sym(&mut self) -> f64 {
        2.0 * self.unit() - 1.0
    }
}

const N_STEP: usize = @NSTEP@;
const N_SELECT: usize = @NSELECT@;
/// Init's bounding box of offsets (from the scenario, on the host).
const LO: [f64; 2] = @LO@;
const HI: [f64; 2] = @HI@;

fn print_step(line: &mut Line, traj: usize, k: usize, x: &[f64; ps::NX]) {
    line.str("S").hex(traj as u64).hex(k as u64);
    for v in x {
        line.f(*v);
    }
    match ps::step(traj, k, x) {
        Ok(u) => {
            line.hex(0);
            for v in u {
                line.f(v);
            }
        }
        Err(e) => {
            line.hex(e.code() as u64);
        }
    }
    line.put();
}

fn print_select(line: &mut Line, x: &[f64; ps::NX]) {
    line.str("I");
    for v in x {
        line.f(*v);
    }
    match ps::select(x) {
        Ok(t) => line.hex(0).hex(t as u64),
        Err(e) => line.hex(e.code() as u64),
    };
    line.put();
}

#[no_mangle]
pub extern "C" fn firmware_main() -> ! {
    let mut line = Line::new();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    line.str("BEGIN").hex(ps::NX as u64).hex(ps::NU as u64).hex(ps::NTRAJ as u64);
    line.put();
    for t in 0..ps::NTRAJ {
        line.str("G").hex(t as u64).hex(ps::goal_step(t).map_or(u64::MAX, |k| k as u64));
        line.put();
    }
    let mut x = [0.0; ps::NX];
    for i in 0..N_STEP {
        let traj = rng.below(ps::NTRAJ);
        let kg = match ps::goal_step(traj) {
            Some(kg) if kg > 0 => kg,
            _ => exit(ADP_STOPPED_RUNTIME_ERROR_UNKNOWN),
        };
        let k = rng.below(kg);
        // Mostly near the nominal; every tenth state far from it.
        let scale = if i % 10 == 9 { 10.0 } else { 0.05 };
        let q = tables::Q[tables::Q_START[traj] as usize + k];
        for (j, xj) in x.iter_mut().enumerate() {
            *xj = if j < ps::NQ { q[j] + scale * rng.sym() } else { rng.sym() };
        }
        print_step(&mut line, traj, k, &x);
    }
    // The refusals: past the goal step, no such trajectory, non-finite entries.
    for t in 0..ps::NTRAJ {
        let kg = ps::goal_step(t).unwrap_or(0);
        print_step(&mut line, t, kg, &x);
        print_step(&mut line, t, kg.wrapping_sub(1), &x);
    }
    print_step(&mut line, ps::NTRAJ, 0, &x);
    print_step(&mut line, usize::MAX, 0, &x);
    for i in 0..30 {
        let mut y = x;
        y[rng.below(ps::NX)] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][i % 3];
        print_step(&mut line, 0, 0, &y);
    }
    // select: in and around Init, a fixed coordinate moved, non-finite entries, the ellipses'
    // centres.
    for i in 0..N_SELECT {
        let mut x = tables::BASE_STATE;
        for j in 0..2 {
            let w = HI[j] - LO[j];
            x[tables::VARY[j] as usize] = LO[j] - 0.25 * w + 1.5 * w * rng.unit();
        }
        if i % 50 == 0 && tables::NFIXED > 0 {
            x[tables::FIXED[rng.below(tables::NFIXED)] as usize] += if i % 100 == 0 { 1e-300 } else { 0.5 };
        }
        if i % 97 == 0 {
            x[rng.below(ps::NX)] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][i % 3];
        }
        print_select(&mut line, &x);
    }
    for c in tables::ELLIPSE_CENTER.iter() {
        let mut x = tables::BASE_STATE;
        for j in 0..2 {
            x[tables::VARY[j] as usize] = c[j];
        }
        print_select(&mut line, &x);
    }
    line.str("END");
    line.put();
    exit(ADP_STOPPED_APPLICATION_EXIT)
}

#[no_mangle]
pub extern "C" fn firmware_fault() -> ! {
    let mut line = Line::new();
    line.str("FAULT");
    line.put();
    exit(ADP_STOPPED_RUNTIME_ERROR_UNKNOWN)
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    let mut line = Line::new();
    line.str("PANIC");
    line.put();
    exit(ADP_STOPPED_RUNTIME_ERROR_UNKNOWN)
}
"#;
