//! What the two firmware binaries share: the semihosting exit.
#![no_std]

use cortex_m_semihosting::debug;

/// Ends the QEMU run through semihosting with status 0 (`ok`) or 1.
pub fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    #[allow(clippy::empty_loop)]
    loop {}
}
