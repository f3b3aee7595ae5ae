//! Figures for the host, and the exit status.
//!
//! Every measured figure is printed on its own line as `FIGURE <name> <integer>`;
//! `cargo xtask firmware` collects those lines, compares them with the snapshot and the
//! budgets, and echoes everything else.

use cortex_m_semihosting::{hprintln, nr};

/// `SYS_EXIT_EXTENDED`: exit with a reason code and a status the host sees as-is.
const SYS_EXIT_EXTENDED: usize = 0x20;
/// `ADP_Stopped_ApplicationExit`.
const APPLICATION_EXIT: usize = 0x2_0026;

/// Prints one figure for the host to collect.
pub fn figure(name: &str, value: u64) {
    hprintln!("FIGURE {} {}", name, value);
}

/// Prints the figure `<prefix>_<name>`.
pub fn figure_parts(prefix: &str, name: &str, value: u64) {
    hprintln!("FIGURE {}_{} {}", prefix, name, value);
}

/// True when the host command line (semihosting `SYS_GET_CMDLINE`; QEMU builds it from
/// `-semihosting-config ...,arg=WORD`) contains `word` as a whole word.
pub fn host_arg(word: &str) -> bool {
    let mut buf = [0u8; 128];
    let mut block = [buf.as_mut_ptr() as usize, buf.len()];
    // SAFETY: SYS_GET_CMDLINE writes at most `block[1]` bytes to `block[0]` and stores the
    // length back into `block[1]`; both live until the call returns.
    let status =
        unsafe { cortex_m_semihosting::syscall1(nr::GET_CMDLINE, block.as_mut_ptr() as usize) };
    if status != 0 {
        return false;
    }
    let len = block[1].min(buf.len());
    buf[..len]
        .split(|&b| b == b' ')
        .any(|w| w == word.as_bytes())
}

/// Ends the QEMU run with `status` as the process exit status.
pub fn exit(status: u32) -> ! {
    let block = [APPLICATION_EXIT, status as usize];
    // SAFETY: SYS_EXIT_EXTENDED takes a pointer to a two-word block (reason, subcode).
    unsafe {
        cortex_m_semihosting::syscall(SYS_EXIT_EXTENDED, &block);
    }
    // Not reached under QEMU; a debugger may resume, so fall back to plain SYS_EXIT.
    // SAFETY: REPORT_EXCEPTION takes the reason code in r1.
    unsafe {
        cortex_m_semihosting::syscall1(nr::REPORT_EXCEPTION, APPLICATION_EXIT + 1);
    }
    loop {
        cortex_m::asm::bkpt();
    }
}
