//! The discrete vocabulary shared by the world, the trials and the Baltazar file format:
//! actions, object features and the four perceptions, with the exact state names of
//! `variables.tsv` (Salvi et al. 2012), so that simulated and real tables can be compared.

use serde::{Deserialize, Serialize};

/// Declares one part of the vocabulary: the enum (ordered as its index), `ALL` in index order,
/// `name` (the state name used in tables), `index` and `from_name` (the state name or one of
/// its listed alternative spellings, exact, lower case where the names are).
macro_rules! vocabulary {
    (
        $(#[$meta:meta])*
        pub enum $ty:ident {
            $( $(#[$vmeta:meta])* $variant:ident => $state:literal $(| $alias:literal)* ),+ $(,)?
        }
    ) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
        $(#[$meta])*
        pub enum $ty {
            $( $(#[$vmeta])* $variant ),+
        }

        impl $ty {
            /// Every value in index order (the order of `variables.tsv` and of table columns).
            pub const ALL: [$ty; [$($state),+].len()] = [$($ty::$variant),+];

            /// The state name used in trial tables.
            pub fn name(self) -> &'static str {
                match self {
                    $( $ty::$variant => $state ),+
                }
            }

            /// Index in `ALL`.
            pub fn index(self) -> usize {
                self as usize
            }

            /// Parses a state name or one of its alternative spellings.
            pub fn from_name(name: &str) -> Option<$ty> {
                match name {
                    $( $state $(| $alias)* => Some($ty::$variant), )+
                    _ => None,
                }
            }
        }
    };
}

vocabulary! {
    /// One of the robot's motor primitives.
    #[serde(rename_all = "lowercase")]
    pub enum Action {
        Grasp => "grasp",
        Tap => "tap",
        Touch => "touch",
    }
}

vocabulary! {
    /// The colour cluster of an object. Colour is a label only: the dynamics never read it.
    #[serde(rename_all = "lowercase")]
    pub enum Colour {
        Green1 => "green1",
        Green2 => "green2",
        Yellow => "yellow",
        Blue => "blue",
    }
}

vocabulary! {
    /// The shape cluster of an object. Written `ball` in the world file and `circle` in trial
    /// tables (the name the Baltazar data uses); both spellings are accepted on input.
    #[serde(rename_all = "lowercase")]
    pub enum Shape {
        #[serde(alias = "circle")]
        Ball => "circle" | "ball",
        Box => "box",
    }
}

vocabulary! {
    /// The size cluster of an object.
    #[serde(rename_all = "lowercase")]
    pub enum Size {
        Small => "small",
        Medium => "medium",
        Big => "big",
    }
}

vocabulary! {
    /// One of the four continuous perceptions the Baltazar robot measured; its name is the
    /// variable name of the table headers.
    pub enum Perception {
        ObjVel => "ObjVel",
        ObjHandVel => "ObjHandVel",
        HandVel => "HandVel",
        Contact => "Contact",
    }
}

impl Perception {
    /// The state names of the Baltazar data set, in centroid order.
    pub fn default_states(self) -> &'static [&'static str] {
        match self {
            Perception::ObjVel | Perception::ObjHandVel => &["slow", "medium", "fast"],
            Perception::HandVel => &["slow", "fast"],
            Perception::Contact => &["short", "long"],
        }
    }
}
