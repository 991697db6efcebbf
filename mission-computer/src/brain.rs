//! What decides: anything that maps an [`Observation`] to an [`Action`], once per decision.

use runtime::{Action, Observation};

/// A decision maker: one action per decision period.
pub trait Brain {
    /// The action for this observation.
    fn act(&mut self, obs: &Observation) -> Action;
}

impl<F: FnMut(&Observation) -> Action> Brain for F {
    fn act(&mut self, obs: &Observation) -> Action {
        self(obs)
    }
}

/// A learned policy from a model blob (the runtime's validated loader and inference).
#[derive(Clone, Copy, Debug)]
pub struct PolicyBrain<'a>(pub runtime::Policy<'a>);

impl<'a> PolicyBrain<'a> {
    /// Validates `blob` and wraps it.
    pub fn from_bytes(blob: &'a [u8]) -> Result<PolicyBrain<'a>, runtime::LoadError> {
        runtime::Policy::from_bytes(blob).map(PolicyBrain)
    }
}

impl Brain for PolicyBrain<'_> {
    fn act(&mut self, obs: &Observation) -> Action {
        self.0.act(obs)
    }
}
