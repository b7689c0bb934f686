//! The viewer's key bindings, written once as data: [`BINDINGS`] is both what a key press
//! looks up and the help the overlay prints.

use winit::keyboard::{Key, NamedKey};

/// What a key does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Play or pause the animation.
    PlayPause,
    /// One frame back (paused).
    StepBack,
    /// One frame on (paused).
    StepOn,
    /// Ten frames back.
    ScrubBack,
    /// Ten frames on.
    ScrubOn,
    /// The next blocker method: the scene's own, PSF for rigid blockers, SHEXP for all.
    NextMethod,
    /// The next exp method of sphere blockers.
    NextExp,
    /// One SH order lower.
    OrderDown,
    /// One SH order higher.
    OrderUp,
    /// Sphere blockers on or off.
    ToggleSpheres,
    /// The visibility window on or off (the scene's, else Hanning of width order + 2).
    ToggleVisibilityWindow,
    /// A separated sun's shadows from the blockers' spheres or from SH.
    ToggleSunShadows,
    /// Field blockers on or off.
    ToggleFields,
    /// Stage times with a device wait after every stage (device work per stage) or without.
    ToggleSyncStages,
    /// The error of the frame shown against a ray-traced reference.
    Reference,
    /// Back to the scene's camera.
    ResetCamera,
    /// Overlay on or off.
    ToggleOverlay,
    /// The key help in the overlay on or off.
    ToggleHelp,
    /// Close the window.
    Quit,
}

/// A key the bindings name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyName {
    /// A character key, lower case.
    Char(char),
    /// A named key.
    Named(NamedKey),
}

impl KeyName {
    fn label(self) -> String {
        match self {
            KeyName::Char(c) => c.to_ascii_uppercase().to_string(),
            KeyName::Named(NamedKey::Space) => "Space".into(),
            KeyName::Named(NamedKey::ArrowLeft) => "Left".into(),
            KeyName::Named(NamedKey::ArrowRight) => "Right".into(),
            KeyName::Named(NamedKey::PageUp) => "PgUp".into(),
            KeyName::Named(NamedKey::PageDown) => "PgDn".into(),
            KeyName::Named(NamedKey::Escape) => "Esc".into(),
            KeyName::Named(other) => format!("{other:?}"),
        }
    }

    fn matches(self, key: &Key) -> bool {
        match (self, key) {
            (KeyName::Char(c), Key::Character(s)) => {
                let mut chars = s.chars();
                chars.next().map(|k| k.to_ascii_lowercase()) == Some(c) && chars.next().is_none()
            }
            (KeyName::Named(n), Key::Named(k)) => n == *k,
            _ => false,
        }
    }
}

/// One binding: its key, its action and its help text.
#[derive(Clone, Copy, Debug)]
pub struct Binding {
    /// The key.
    pub key: KeyName,
    /// What it does.
    pub action: Action,
    /// Its help, a few words.
    pub help: &'static str,
}

const fn bind(key: KeyName, action: Action, help: &'static str) -> Binding {
    Binding { key, action, help }
}

/// Every key binding.
pub const BINDINGS: &[Binding] = &[
    bind(
        KeyName::Named(NamedKey::Space),
        Action::PlayPause,
        "play/pause",
    ),
    bind(
        KeyName::Named(NamedKey::ArrowLeft),
        Action::StepBack,
        "frame -1",
    ),
    bind(
        KeyName::Named(NamedKey::ArrowRight),
        Action::StepOn,
        "frame +1",
    ),
    bind(
        KeyName::Named(NamedKey::PageDown),
        Action::ScrubBack,
        "frame -10",
    ),
    bind(
        KeyName::Named(NamedKey::PageUp),
        Action::ScrubOn,
        "frame +10",
    ),
    bind(KeyName::Char('m'), Action::NextMethod, "method"),
    bind(KeyName::Char('e'), Action::NextExp, "exp"),
    bind(KeyName::Char('['), Action::OrderDown, "order -1"),
    bind(KeyName::Char(']'), Action::OrderUp, "order +1"),
    bind(KeyName::Char('1'), Action::ToggleSpheres, "sphere blockers"),
    bind(KeyName::Char('2'), Action::ToggleFields, "field blockers"),
    bind(
        KeyName::Char('w'),
        Action::ToggleVisibilityWindow,
        "visibility window",
    ),
    bind(KeyName::Char('u'), Action::ToggleSunShadows, "sun shadows"),
    bind(KeyName::Char('s'), Action::ToggleSyncStages, "sync stages"),
    bind(KeyName::Char('r'), Action::Reference, "error vs reference"),
    bind(KeyName::Char('c'), Action::ResetCamera, "reset camera"),
    bind(KeyName::Char('h'), Action::ToggleOverlay, "overlay"),
    bind(KeyName::Named(NamedKey::F1), Action::ToggleHelp, "keys"),
    bind(KeyName::Named(NamedKey::Escape), Action::Quit, "quit"),
];

/// The action bound to `key`.
pub fn action_for(key: &Key) -> Option<Action> {
    BINDINGS
        .iter()
        .find(|b| b.key.matches(key))
        .map(|b| b.action)
}

/// The action of a key named as the help names it (`M`, `]`, `Space`, `Left`, `PgUp`,
/// `F1`, `Esc`; any case), for scripted runs (`prt view --keys`).
pub fn action_named(label: &str) -> Option<Action> {
    BINDINGS
        .iter()
        .find(|b| b.key.label().eq_ignore_ascii_case(label))
        .map(|b| b.action)
}

/// The help lines: the mouse, then every binding, `per_line` to a line.
pub fn help_lines(per_line: usize) -> Vec<String> {
    let mut lines = vec!["mouse: left drag orbit, right drag pan, wheel zoom".to_string()];
    for chunk in BINDINGS.chunks(per_line.max(1)) {
        let items: Vec<String> = chunk
            .iter()
            .map(|b| format!("{} {}", b.key.label(), b.help))
            .collect();
        lines.push(items.join("  "));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_binding_is_found_by_its_key_and_keys_are_unique() {
        for b in BINDINGS {
            let key = match b.key {
                KeyName::Char(c) => Key::Character(c.to_string().into()),
                KeyName::Named(n) => Key::Named(n),
            };
            assert_eq!(action_for(&key), Some(b.action), "{:?}", b.key);
            assert_eq!(
                BINDINGS.iter().filter(|o| o.key == b.key).count(),
                1,
                "{:?} bound twice",
                b.key
            );
        }
        // Upper case finds the same binding; an unbound key finds none.
        assert_eq!(
            action_for(&Key::Character("M".into())),
            Some(Action::NextMethod)
        );
        assert_eq!(action_for(&Key::Character("q".into())), None);
        for b in BINDINGS {
            assert_eq!(action_named(&b.key.label()), Some(b.action), "{:?}", b.key);
        }
        assert_eq!(action_named("space"), Some(Action::PlayPause));
        assert_eq!(action_named("nope"), None);
        let help = help_lines(6).join("\n");
        assert!(
            help.contains("M method") && help.contains("Esc quit"),
            "{help}"
        );
    }
}
