//! SIPP's open list: a bucket queue on (f, h) for a consistent heuristic.

/// The open list, ordered by f, then h, then first pushed — the order a binary heap on
/// `(f, h, node)` would give, without its logarithmic pops (which were a fifth of the search's
/// time). f never decreases during a search (the heuristic is consistent), so entries wait in
/// one bucket per f value; the bucket of the current f is spread into one FIFO per h, and a
/// cursor walks up from the smallest h.
#[derive(Debug, Default)]
pub(crate) struct BucketQueue {
    /// `later[i]` holds the entries with f = `base + i` as (h, node), in push order.
    later: Vec<Vec<(u32, u32)>>,
    base: u32,
    current: usize,
    /// The current f's entries by h: nodes in push order, and how many were taken.
    by_h: Vec<(Vec<u32>, usize)>,
    lowest_h: usize,
    waiting: usize,
}

impl BucketQueue {
    pub(crate) fn reset(&mut self, base: u32) {
        self.later.iter_mut().for_each(Vec::clear);
        for (nodes, taken) in &mut self.by_h {
            nodes.clear();
            *taken = 0;
        }
        self.base = base;
        self.current = 0;
        self.lowest_h = usize::MAX;
        self.waiting = 0;
    }

    #[inline]
    pub(crate) fn push(&mut self, f: u32, h: u32, node: u32) {
        let i = (f - self.base) as usize;
        if i == self.current {
            self.push_current(h as usize, node);
        } else {
            if i >= self.later.len() {
                self.later.resize_with(i + 1, Vec::new);
            }
            self.later[i].push((h, node));
        }
    }

    #[inline]
    fn push_current(&mut self, h: usize, node: u32) {
        if h >= self.by_h.len() {
            self.by_h.resize_with(h + 1, Default::default);
        }
        self.by_h[h].0.push(node);
        self.lowest_h = self.lowest_h.min(h);
        self.waiting += 1;
    }

    #[inline]
    pub(crate) fn pop(&mut self) -> Option<u32> {
        while self.waiting == 0 {
            self.current += 1;
            self.lowest_h = usize::MAX;
            let mut bucket = std::mem::take(self.later.get_mut(self.current)?);
            for &(h, node) in &bucket {
                self.push_current(h as usize, node);
            }
            // Hand the allocation back for the next search.
            bucket.clear();
            self.later[self.current] = bucket;
        }
        loop {
            let (nodes, taken) = &mut self.by_h[self.lowest_h];
            if let Some(&node) = nodes.get(*taken) {
                *taken += 1;
                self.waiting -= 1;
                return Some(node);
            }
            nodes.clear();
            *taken = 0;
            self.lowest_h += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pops_by_f_then_h_then_push_order() {
        let mut queue = BucketQueue::default();
        queue.reset(3);
        queue.push(4, 1, 10);
        queue.push(3, 2, 11);
        queue.push(3, 0, 12);
        queue.push(3, 2, 13);
        assert_eq!(queue.pop(), Some(12));
        // Pushed while f = 3 is being taken: joins the current bucket at its h.
        queue.push(3, 1, 14);
        let rest: Vec<u32> = std::iter::from_fn(|| queue.pop()).collect();
        assert_eq!(rest, [14, 11, 13, 10]);
        // A reset queue is empty and reusable from a new base.
        queue.reset(7);
        assert_eq!(queue.pop(), None);
        queue.push(9, 0, 1);
        assert_eq!(queue.pop(), Some(1));
    }
}
