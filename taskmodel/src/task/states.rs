//! State enumeration: a state holds one object per slot (the empty object included); with `n`
//! objects and slots `s_0 .. s_{k-1}`, state `x = sum_j i_j * n^(k-1-j)` (the first slot is
//! most significant, so for the recycling game `x = 4*i_Left + i_Right`), and the invalid
//! state comes last (`x = n^k`). State names are `(E, Ball)`; the invalid state has its own
//! name (`INV`). Indices, names and their parsing, all as methods of [`Task`].

use super::Task;

impl Task {
    /// Number of states: every slot filling plus the invalid state.
    pub fn num_states(&self) -> usize {
        self.objects.len().pow(self.slots.len() as u32) + 1
    }
    /// Index of the invalid state (the last one).
    pub fn invalid_state(&self) -> usize {
        self.num_states() - 1
    }
    pub fn invalid_state_name(&self) -> &str {
        &self.invalid_state
    }
    /// The object in each slot, or `None` for the invalid state or an out-of-range index.
    pub fn state_slots(&self, x: usize) -> Option<Vec<usize>> {
        if x >= self.invalid_state() {
            return None;
        }
        let n = self.objects.len();
        let mut slots = vec![0; self.slots.len()];
        let mut rest = x;
        for s in (0..self.slots.len()).rev() {
            slots[s] = rest % n;
            rest /= n;
        }
        Some(slots)
    }
    /// The state holding `objects[s]` in slot `s`; `None` if the length or an index is wrong.
    pub fn state_from_slots(&self, objects: &[usize]) -> Option<usize> {
        if objects.len() != self.slots.len() || objects.iter().any(|&o| o >= self.objects.len()) {
            return None;
        }
        Some(
            objects
                .iter()
                .fold(0, |acc, &o| acc * self.objects.len() + o),
        )
    }
    /// `(E, Ball)` style name, or the invalid state's name.
    pub fn state_name(&self, x: usize) -> String {
        match self.state_slots(x) {
            Some(slots) => {
                let names: Vec<&str> = slots
                    .iter()
                    .map(|&o| self.objects[o].name.as_str())
                    .collect();
                format!("({})", names.join(", "))
            }
            None => self.invalid_state.clone(),
        }
    }
    pub fn state_names(&self) -> Vec<String> {
        (0..self.num_states()).map(|x| self.state_name(x)).collect()
    }
    /// Parses a state name (`(E, Ball)`, spaces optional, names case-sensitive) or the
    /// invalid state's name.
    pub fn parse_state(&self, name: &str) -> Option<usize> {
        let name = name.trim();
        if name == self.invalid_state {
            return Some(self.invalid_state());
        }
        let inner = name.strip_prefix('(')?.strip_suffix(')')?;
        let objects: Option<Vec<usize>> = inner
            .split(',')
            .map(|p| self.object_index(p.trim()))
            .collect();
        self.state_from_slots(&objects?)
    }
    /// The state reached when the object in `slot` is removed (the slot becomes empty).
    pub fn with_slot_emptied(&self, x: usize, slot: usize) -> Option<usize> {
        let mut slots = self.state_slots(x)?;
        *slots.get_mut(slot)? = self.empty_object;
        self.state_from_slots(&slots)
    }
    /// A short description of the valid state names for error messages.
    pub fn state_name_hint(&self) -> String {
        let objects: Vec<String> = self.objects.iter().map(|o| o.name.clone()).collect();
        format!(
            "a tuple of {} object names from {{{}}} such as {}, or {}",
            self.slots.len(),
            objects.join(", "),
            self.state_name(1.min(self.invalid_state() - 1)),
            self.invalid_state
        )
    }
}
