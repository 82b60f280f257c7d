//! Who may drive a body (DESIGN.md, trust). The simulator takes messages for a body only from
//! the process it admitted for it, and knows a sender by what the transport says of it (the
//! process id in iceoryx2's port id), never by a payload field that others can read and copy.
//!
//! Admission is by the run's secret: 16 random bytes in the run folder, readable by the run's
//! user alone (the folder is theirs, mode 0700, and the file 0600), which `fleet up` or the
//! first process of a run started by hand writes. A robot process proves that it may drive
//! robot K by sending, in its reports, a keyed hash of (K, its own process id) under the
//! secret ([`proof`]). Another process that reads the proof off the bus cannot use it: its
//! own messages carry its own process id, for which the proof is wrong. A process of another
//! Unix user cannot read the secret, nor open the run's shared memory.
//!
//! The simulator admits a process for a body when the body has no driver (the run's start,
//! or its driver is lost and it rejoins), and only with a proof that holds for the robot and
//! the sender. Once admitted, its messages are known by its process id alone.

use std::hash::Hasher;

use siphasher::sip128::{Hasher128, SipHasher13};

/// A run's secret.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct RunSecret(pub [u8; 16]);

impl std::fmt::Debug for RunSecret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never printed.
        f.write_str("RunSecret(..)")
    }
}

/// The proof that process `pid` may drive robot `id` (1-based) of the run of `secret`.
pub fn proof(secret: &RunSecret, id: u32, pid: u32) -> [u64; 2] {
    let (k0, k1) = secret.0.split_at(8);
    let key = |b: &[u8]| u64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
    let mut h = SipHasher13::new_with_keys(key(k0), key(k1));
    h.write(b"fleet admission");
    h.write_u32(id);
    h.write_u32(pid);
    let h = h.finish128();
    [h.h1, h.h2]
}

/// Whether `claimed` proves that process `pid` may drive robot `id`.
pub fn admits(secret: &RunSecret, id: u32, pid: u32, claimed: [u64; 2]) -> bool {
    // (Not constant time: the proof of a wrong guess tells nothing of the right one.)
    proof(secret, id, pid) == claimed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_proof_holds_for_its_robot_and_process_only() {
        let secret = RunSecret(*b"0123456789abcdef");
        let other = RunSecret(*b"0123456789abcdeF");
        let p = proof(&secret, 3, 4242);
        assert!(admits(&secret, 3, 4242, p));
        assert!(
            !admits(&secret, 3, 4243, p),
            "a copied proof from another process"
        );
        assert!(!admits(&secret, 4, 4242, p), "another robot");
        assert!(!admits(&other, 3, 4242, p), "another run");
        assert_ne!(proof(&secret, 3, 4242), [0, 0]);
        assert_eq!(format!("{secret:?}"), "RunSecret(..)");
    }
}
