//! Event counters indexed by an enum: [`Counts<K>`] holds one `u64` per
//! variant of `K`, so a counter can only be read or bumped by naming its
//! variant, and the number of counters follows the enum.
//!
//! An enum becomes a key with [`count_keys!`], which declares it together
//! with its `ALL` list and its snake-case names: the variant list is written
//! once, and the array size, the list and the names are derived from it.

use std::fmt::Debug;

/// An enum whose variants index a [`Counts`]; implemented by [`count_keys!`].
pub trait CountKey: Copy + 'static {
    /// One `u64` per variant: `[u64; N]`.
    type Array: Copy + Default + Debug + PartialEq + Eq + AsRef<[u64]> + AsMut<[u64]>;
    /// Every variant, in declaration order (the order of `Counts::iter`).
    const VARIANTS: &'static [Self];
    /// The position of the variant in [`Self::VARIANTS`].
    fn index(self) -> usize;
    /// A stable snake-case name for logs and summaries.
    fn as_str(self) -> &'static str;
}

/// One counter per variant of `K`.
pub struct Counts<K: CountKey> {
    values: K::Array,
}

// By hand, not derived: a derive would also ask `K` itself for the trait
// (`K: Default` ...), which a key enum has no reason to implement.
impl<K: CountKey> Clone for Counts<K> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<K: CountKey> Copy for Counts<K> {}

impl<K: CountKey> Default for Counts<K> {
    fn default() -> Self {
        Self {
            values: K::Array::default(),
        }
    }
}

impl<K: CountKey> PartialEq for Counts<K> {
    fn eq(&self, other: &Self) -> bool {
        self.values == other.values
    }
}

impl<K: CountKey> Eq for Counts<K> {}

impl<K: CountKey> Counts<K> {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn get(&self, key: K) -> u64 {
        self.values.as_ref()[key.index()]
    }

    /// Adds one to the counter of `key`.
    pub fn bump(&mut self, key: K) {
        self.add(key, 1);
    }

    /// Adds `n` to the counter of `key` (saturating: a counter never wraps).
    pub fn add(&mut self, key: K, n: u64) {
        let value = &mut self.values.as_mut()[key.index()];
        *value = value.saturating_add(n);
    }

    /// The sum over all keys.
    pub fn total(&self) -> u64 {
        self.values
            .as_ref()
            .iter()
            .fold(0u64, |sum, v| sum.saturating_add(*v))
    }

    /// Every key with its count, in declaration order.
    pub fn iter(&self) -> impl Iterator<Item = (K, u64)> + '_ {
        K::VARIANTS.iter().map(|&k| (k, self.get(k)))
    }
}

impl<K: CountKey + Debug> Debug for Counts<K> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_map().entries(self.iter()).finish()
    }
}

/// Declares a fieldless enum that keys a [`Counts`]:
///
/// ```
/// ads_gateway::count_keys! {
///     /// Why a thing was dropped.
///     pub enum Drop {
///         /// Too late.
///         Late => "late",
///         Corrupt => "corrupt",
///     }
/// }
/// let mut c = ads_gateway::gateway::counts::Counts::<Drop>::new();
/// c.bump(Drop::Late);
/// assert_eq!(c.get(Drop::Late), 1);
/// assert_eq!(Drop::ALL.len(), 2);
/// ```
///
/// Besides the [`CountKey`] impl it gives the enum `ALL: [Self; N]` and an
/// inherent `as_str`.
#[macro_export]
macro_rules! count_keys {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $($(#[$vmeta:meta])* $variant:ident => $label:literal),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        $vis enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: [$name; [$($name::$variant),+].len()] = [$($name::$variant),+];

            /// A stable snake-case name for logs and summaries.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => $label),+
                }
            }
        }

        impl $crate::gateway::counts::CountKey for $name {
            type Array = [u64; $name::ALL.len()];
            const VARIANTS: &'static [Self] = &$name::ALL;

            fn index(self) -> usize {
                self as usize
            }

            fn as_str(self) -> &'static str {
                $name::as_str(self)
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::count_keys! {
        /// A test key.
        enum Fruit {
            Apple => "apple",
            Pear => "pear",
            Plum => "plum",
        }
    }

    #[test]
    fn one_counter_per_variant_in_declaration_order() {
        let mut c = Counts::<Fruit>::new();
        c.bump(Fruit::Pear);
        c.add(Fruit::Plum, 3);
        assert_eq!(c.get(Fruit::Apple), 0);
        assert_eq!(c.get(Fruit::Pear), 1);
        assert_eq!(c.total(), 4);
        let listed: Vec<(&str, u64)> = c.iter().map(|(k, n)| (k.as_str(), n)).collect();
        assert_eq!(listed, [("apple", 0), ("pear", 1), ("plum", 3)]);
    }

    #[test]
    fn counters_saturate_instead_of_wrapping() {
        let mut c = Counts::<Fruit>::new();
        c.add(Fruit::Apple, u64::MAX);
        c.bump(Fruit::Apple);
        c.bump(Fruit::Pear);
        assert_eq!(c.get(Fruit::Apple), u64::MAX);
        assert_eq!(c.total(), u64::MAX);
    }
}
