//! Contact networks: connected components of the grains in contact at any step of a window.

/// Union–find over grain indices, with path halving and union by smaller root (so that the
/// root of a component is its smallest grain index: a stable network id).
#[derive(Debug, Clone)]
pub struct Networks {
    parent: Vec<u32>,
    touched: Vec<bool>,
}

impl Networks {
    /// `n` grains, no contact yet.
    pub fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            touched: vec![false; n],
        }
    }

    fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let p = self.parent[a as usize];
            self.parent[a as usize] = self.parent[p as usize];
            a = self.parent[a as usize];
        }
        a
    }

    /// Records a contact between grains i and j (ignored if out of range).
    pub fn join(&mut self, i: u32, j: u32) {
        if i as usize >= self.parent.len() || j as usize >= self.parent.len() {
            return;
        }
        self.touched[i as usize] = true;
        self.touched[j as usize] = true;
        let (a, b) = (self.find(i), self.find(j));
        if a != b {
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            self.parent[hi as usize] = lo;
        }
    }

    /// Network id (smallest grain index of its component) of every grain, `None` for a grain
    /// that was in no contact.
    pub fn labels(&mut self) -> Vec<Option<u32>> {
        (0..self.parent.len() as u32)
            .map(|g| {
                if self.touched[g as usize] {
                    Some(self.find(g))
                } else {
                    None
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_known_clusters_get_two_labels() {
        let mut n = Networks::new(7);
        for (i, j) in [(0, 2), (2, 4), (5, 6)] {
            n.join(i, j);
        }
        let l = n.labels();
        assert_eq!(
            l,
            vec![Some(0), None, Some(0), None, Some(0), Some(5), Some(5)]
        );
    }
}
