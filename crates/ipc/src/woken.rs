//! Which agents woke the coordinator since it last looked: each id once,
//! in the order they woke it. Every coordinator transport keeps one
//! ([`crate::CoordinatorTransport::take_woken`] hands it out).

/// The agents that woke the coordinator, each once, in order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct WokenSet {
    list: Vec<usize>,
    flag: Vec<bool>,
}

impl WokenSet {
    /// An empty set for agents `0..n`.
    pub fn new(n: usize) -> Self {
        WokenSet {
            list: Vec::new(),
            flag: vec![false; n],
        }
    }

    /// Records agent `i` (an id `>= n`, or one already recorded, is ignored).
    pub fn insert(&mut self, i: usize) {
        if let Some(f) = self.flag.get_mut(i) {
            if !*f {
                *f = true;
                self.list.push(i);
            }
        }
    }

    /// Forgets every recorded agent.
    pub fn clear(&mut self) {
        self.list.clear();
        self.flag.iter_mut().for_each(|f| *f = false);
    }

    /// Appends the recorded agents to `out`, in the order they woke the
    /// coordinator, and forgets them.
    pub fn take_into(&mut self, out: &mut Vec<usize>) {
        for &i in &self.list {
            self.flag[i] = false;
        }
        out.append(&mut self.list);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_agent_once_in_wake_order_and_out_of_range_ignored() {
        let mut w = WokenSet::new(4);
        for i in [2, 0, 2, 9, 3, 0] {
            w.insert(i);
        }
        let mut out = vec![7];
        w.take_into(&mut out);
        assert_eq!(out, [7, 2, 0, 3]);
        w.insert(2);
        w.clear();
        w.insert(1);
        let mut out = Vec::new();
        w.take_into(&mut out);
        assert_eq!(out, [1], "cleared agents are forgotten, new ones recorded");
        w.take_into(&mut out);
        assert_eq!(out, [1], "taking forgets");
    }
}
