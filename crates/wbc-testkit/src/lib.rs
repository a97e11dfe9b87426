//! What the wbc tests share, in one place (a dev-dependency only):
//!
//! * [`alloc`]: the counting global allocator behind the "the tick does not allocate"
//!   tests ([`count_allocations!`] declares it in a test binary);
//! * [`model`]: the shipped iCub, the reduced 23-joint model of the balancing controller
//!   and the standing posture in a model's joint order.

pub mod alloc;
pub mod model;

pub use alloc::CountingAllocator;
