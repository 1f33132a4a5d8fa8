//! Parameters a game sets on a character's graph: floats (speed, direction), bools
//! (grounded) and triggers (jump, punch: set once, they happen at the next update's start,
//! where the first ready transition that tests them consumes them).

/// A parameter's type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ParamKind {
    /// A number.
    Float,
    /// true / false.
    Bool,
    /// A one-shot signal ([`super::GraphInstance::fire`]).
    Trigger,
}

/// A parameter of a graph: name, type and value at the start.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamDef {
    /// The name a file and the game use.
    pub name: String,
    /// Its type.
    pub kind: ParamKind,
    /// Initial value (bools: 0 false, 1 true; triggers start unset).
    pub default: f32,
}

impl ParamDef {
    /// A float parameter starting at `default`.
    #[must_use]
    pub fn float(name: &str, default: f32) -> Self {
        ParamDef {
            name: name.into(),
            kind: ParamKind::Float,
            default,
        }
    }

    /// A bool parameter starting at `default`.
    #[must_use]
    pub fn bool(name: &str, default: bool) -> Self {
        ParamDef {
            name: name.into(),
            kind: ParamKind::Bool,
            default: if default { 1.0 } else { 0.0 },
        }
    }

    /// A trigger.
    #[must_use]
    pub fn trigger(name: &str) -> Self {
        ParamDef {
            name: name.into(),
            kind: ParamKind::Trigger,
            default: 0.0,
        }
    }
}

/// A parameter of a graph, by position in its parameter list.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ParamId(pub u16);

/// How a float condition compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Compare {
    /// `param > value`.
    Greater,
    /// `param >= value`.
    GreaterOrEqual,
    /// `param < value`.
    Less,
    /// `param <= value`.
    LessOrEqual,
}

/// A condition of a transition on the parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Condition {
    /// A float parameter compared with a value.
    Float {
        /// The parameter (a float).
        param: ParamId,
        /// The comparison.
        compare: Compare,
        /// The value compared with.
        value: f32,
    },
    /// A bool parameter equal to `value`.
    Bool {
        /// The parameter (a bool).
        param: ParamId,
        /// The value it must have.
        value: bool,
    },
    /// A trigger that is set (consumed when the transition fires).
    Trigger(ParamId),
}

impl Condition {
    /// The parameter tested.
    #[must_use]
    pub fn param(&self) -> ParamId {
        match *self {
            Condition::Float { param, .. } | Condition::Bool { param, .. } => param,
            Condition::Trigger(p) => p,
        }
    }

    /// The type of parameter the condition needs.
    #[must_use]
    pub fn kind(&self) -> ParamKind {
        match self {
            Condition::Float { .. } => ParamKind::Float,
            Condition::Bool { .. } => ParamKind::Bool,
            Condition::Trigger(_) => ParamKind::Trigger,
        }
    }

    /// Whether the condition holds for `values` (one per parameter; bools and triggers
    /// are 0 or 1).
    ///
    /// # Panics
    /// If `values` has no entry for the parameter (a graph checks this when built).
    #[must_use]
    pub fn holds(&self, values: &[f32]) -> bool {
        let v = values[self.param().0 as usize];
        match *self {
            Condition::Float { compare, value, .. } => match compare {
                Compare::Greater => v > value,
                Compare::GreaterOrEqual => v >= value,
                Compare::Less => v < value,
                Compare::LessOrEqual => v <= value,
            },
            Condition::Bool { value, .. } => (v != 0.0) == value,
            Condition::Trigger(_) => v != 0.0,
        }
    }
}
