//! The schedule publisher: the simulator's one publisher of the fleet's reservation schedule.
//!
//! Each sample is written over what the loaned sample held before. iceoryx2 hands out the
//! samples of a publisher's pool again once no reader holds them, with their bytes as the
//! last send left them; [`crate::schedule`] marks in every sample which table it holds and
//! brings it up to date with the few paths it missed, instead of writing a whole table of
//! megabytes for every path of the chain.

use std::fmt::Debug;
use std::mem::MaybeUninit;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::LoanError;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use crate::protocol::{self, RunShape, ScheduleBlock, ScheduleHeader, ScheduleLayout, Topic};

use super::{cause, port_error, BusError};

/// Whether a schedule sample went out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Loaned {
    Sent,
    /// Every sample of the pool is still in readers' hands; try again on the next pass.
    PoolEmpty,
    /// The writer found the sample too small and did not send it.
    Unsent,
}

/// The schedule's publisher.
pub struct SchedulePublisher<S: iceoryx2::service::Service> {
    publisher: Publisher<S, [ScheduleBlock], ScheduleHeader>,
}

impl<S: iceoryx2::service::Service> SchedulePublisher<S> {
    pub(super) fn new(
        service: &publish_subscribe::PortFactory<S, [ScheduleBlock], ScheduleHeader>,
        shape: RunShape,
    ) -> Result<Self, BusError> {
        let name = Topic::Schedule.service_name();
        let initial = ScheduleLayout::initial(shape.cells, shape.robots, shape.side).blocks();
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(initial)
            // A run whose paths or spills outgrow the first size gets larger samples.
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .override_sample_preallocation(|_| protocol::HUB_POOL_SAMPLES)
            .create()
            .map_err(|e| port_error(name, "publisher")(cause(e)))?;
        Ok(Self { publisher })
    }

    /// See [`super::Outlet::update_connections`].
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.publisher
            .update_connections()
            .map_err(|e| send_error(cause(e)))
    }

    /// Loans a sample of `blocks` blocks, holding whatever it held when it was last sent (or
    /// zeros, if it was never used), has `write` fill in the header and the blocks, and
    /// sends it if `write` says so (it returns false when the sample could not take what it
    /// had to hold; the sample goes back to the pool unsent).
    pub fn publish(
        &self,
        blocks: usize,
        write: impl FnOnce(&mut ScheduleHeader, &mut [ScheduleBlock]) -> bool,
    ) -> Result<Loaned, BusError> {
        let mut sample = match self.publisher.loan_slice_uninit(blocks) {
            Ok(sample) => sample,
            Err(LoanError::OutOfMemory) => return Ok(Loaned::PoolEmpty),
            Err(e) => return Err(send_error(cause(e))),
        };
        let mut header = ScheduleHeader::default();
        {
            let payload: &mut [MaybeUninit<ScheduleBlock>] = sample.payload_mut();
            // SAFETY: the payload is memory of a shared-memory mapping, whose bytes are always
            // defined: zero-filled by the kernel for a sample never used, or what the last
            // send of this publisher left in it. `ScheduleBlock` is plain old data, valid for
            // any bytes, and the slice keeps its length and alignment.
            let blocks: &mut [ScheduleBlock] = unsafe {
                &mut *(payload as *mut [MaybeUninit<ScheduleBlock>] as *mut [ScheduleBlock])
            };
            if !write(&mut header, blocks) {
                return Ok(Loaned::Unsent);
            }
        }
        *sample.user_header_mut() = header;
        // SAFETY: every block is defined (see above); `write` changed only what it meant to.
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(|e| send_error(cause(e)))?;
        Ok(Loaned::Sent)
    }
}

fn send_error(source: super::Cause) -> BusError {
    BusError::Send {
        service: Topic::Schedule.service_name().to_string(),
        source,
    }
}

impl<S: iceoryx2::service::Service> Debug for SchedulePublisher<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SchedulePublisher")
    }
}

/// The whole pages of a sample a process has read, for [`SamplePages::forget`]: a robot's
/// search touches megabytes of the schedule's table on a large map (64 bytes a cell: 4.2 MB
/// on den520d), and the pages it touched counted in its resident memory for the rest of the
/// run, although every robot shares them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SamplePages {
    first: usize,
    len: usize,
}

impl SamplePages {
    /// The whole pages that `sample` (borrowed from a subscriber) lies on; `None` if it
    /// covers no whole page.
    pub fn of<T>(sample: &[T]) -> Option<Self> {
        let page = rustix::param::page_size();
        let start = sample.as_ptr() as usize;
        let end = start + std::mem::size_of_val(sample);
        let first = start.div_ceil(page) * page;
        let last = end / page * page;
        (last > first).then_some(Self {
            first,
            len: last - first,
        })
    }

    /// Drops this process's page-table entries for the pages: the bytes stay in shared
    /// memory, and a later read faults them back in.
    ///
    /// # Safety
    ///
    /// The subscriber the sample came from must not have been called since (it unmaps the
    /// segment of a publisher that left, and another mapping could then take the addresses,
    /// whose pages this would discard); nothing may point into the pages.
    pub unsafe fn forget(self) {
        // SAFETY: by the caller's word the range is still the publisher's data segment,
        // mapped from shared memory, where MADV_DONTNEED only unmaps this process's pages.
        let _ = unsafe {
            rustix::mm::madvise(
                self.first as *mut std::ffi::c_void,
                self.len,
                rustix::mm::Advice::LinuxDontNeed,
            )
        };
    }
}
