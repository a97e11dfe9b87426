//! A wake-up counter another thread (a C++ library's, here YARP's) can write to and a
//! loop can wait on beside other descriptors (`ppoll`): Linux's `eventfd`, non-blocking.

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};

/// A non-blocking eventfd, closed on exec. Writers add to its counter (8 bytes, native
/// endian); it is readable while the counter is not 0.
#[derive(Debug)]
pub struct EventFd(OwnedFd);

impl EventFd {
    pub fn new() -> io::Result<EventFd> {
        // SAFETY: a plain syscall; a non-negative result is a descriptor we own.
        let fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: `fd` was just created and is owned by nobody else.
        Ok(EventFd(unsafe { OwnedFd::from_raw_fd(fd) }))
    }

    /// The descriptor, to hand to a writer or to poll; it stays this object's.
    pub fn raw(&self) -> RawFd {
        self.0.as_raw_fd()
    }

    /// Takes the pending wake-ups without blocking (the counter back to 0): whether
    /// there were any. Allocation-free.
    pub fn take(&self) -> bool {
        let mut n = 0u64;
        // SAFETY: reads the 8-byte counter into `n`; EAGAIN when it is 0.
        let r = unsafe { libc::read(self.raw(), (&mut n as *mut u64).cast(), 8) };
        r == 8 && n > 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_is_taken_once() {
        let e = EventFd::new().unwrap();
        assert!(!e.take(), "nothing written yet");
        let one = 1u64;
        for _ in 0..3 {
            // SAFETY: an 8-byte write from an 8-byte value to our own descriptor.
            assert_eq!(unsafe { libc::write(e.raw(), (&one as *const u64).cast(), 8) }, 8);
        }
        assert!(e.take(), "three writes, one take");
        assert!(!e.take(), "the counter is back to 0");
    }
}
