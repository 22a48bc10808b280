//! The CiA 402 drive state machine: states from the statusword, commands as
//! controlwords, and the transition table (CiA 402-2 §7.3, figure "state machine").
//!
//! ```text
//!  power on ─► NotReadyToSwitchOn ─(1, automatic)─► SwitchOnDisabled ◄─────────────┐
//!                 SwitchOnDisabled ─(2 Shutdown)─► ReadyToSwitchOn                   │
//!                  ReadyToSwitchOn ─(3 SwitchOn)─► SwitchedOn   (3+4 EnableOperation)│
//!                       SwitchedOn ─(4 EnableOperation)─► OperationEnabled           │
//!   OperationEnabled ─(5 SwitchOn = disable operation)─► SwitchedOn                  │
//!   SwitchedOn ─(6 Shutdown)─► ReadyToSwitchOn   OperationEnabled ─(8 Shutdown)─► ReadyToSwitchOn
//!   ReadyToSwitchOn, SwitchedOn ─(7, 10 DisableVoltage | QuickStop)──────────────────┤
//!   OperationEnabled ─(9 DisableVoltage)─────────────────────────────────────────────┤
//!   OperationEnabled ─(11 QuickStop)─► QuickStopActive ─(12 DisableVoltage)───────────┤
//!   QuickStopActive ─(16 EnableOperation, if the quick stop option code allows)─► OperationEnabled
//!   any ─(13 fault)─► FaultReactionActive ─(14 automatic)─► Fault ─(15 FaultReset)────┘
//! ```

/// A CiA 402 drive state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum State {
    /// Initialising after power on; no command is accepted.
    NotReadyToSwitchOn,
    /// Initialised, power stage off; waiting for Shutdown.
    SwitchOnDisabled,
    /// Ready; high voltage may be applied.
    ReadyToSwitchOn,
    /// Power stage on, not yet following the target.
    SwitchedOn,
    /// Power stage on, following the target (in CSP: each latched target).
    OperationEnabled,
    /// Quick stop: stopping / holding.
    QuickStopActive,
    /// A fault was detected; the fault reaction is running.
    FaultReactionActive,
    /// Fault; waiting for a fault reset.
    Fault,
    /// A statusword no state matches (the raw word is kept). The master treats it
    /// as "not ready".
    Unknown(u16),
}

/// Decodes a statusword (0x6041) with the standard masks: 0x004F for
/// NotReadyToSwitchOn (`x0xx 0000`), SwitchOnDisabled (`x1xx 0000`),
/// FaultReactionActive (`x0xx 1111`) and Fault (`x0xx 1000`); 0x006F for
/// ReadyToSwitchOn (`x01x 0001`), SwitchedOn (`x01x 0011`), OperationEnabled
/// (`x01x 0111`) and QuickStopActive (`x00x 0111`).
pub fn decode_statusword(sw: u16) -> State {
    match sw & 0x004F {
        0x0000 => return State::NotReadyToSwitchOn,
        0x0040 => return State::SwitchOnDisabled,
        0x000F => return State::FaultReactionActive,
        0x0008 => return State::Fault,
        _ => {}
    }
    match sw & 0x006F {
        0x0021 => State::ReadyToSwitchOn,
        0x0023 => State::SwitchedOn,
        0x0027 => State::OperationEnabled,
        0x0007 => State::QuickStopActive,
        _ => State::Unknown(sw),
    }
}

/// Statusword bit 9: remote (the drive is controlled over the bus).
pub const SW_REMOTE: u16 = 0x0200;
/// Statusword bit 12 in CSP: the drive follows the target (0: target ignored).
pub const SW_CSP_FOLLOWING: u16 = 0x1000;

/// The state bits (bits 0–3, 5, 6) of a statusword in `state`, as a drive sends
/// them; `Unknown(w)` gives `w`.
pub fn encode_statusword(state: State) -> u16 {
    match state {
        State::NotReadyToSwitchOn => 0x0000,
        State::SwitchOnDisabled => 0x0040,
        State::ReadyToSwitchOn => 0x0021,
        State::SwitchedOn => 0x0023,
        State::OperationEnabled => 0x0027,
        State::QuickStopActive => 0x0007,
        State::FaultReactionActive => 0x000F,
        State::Fault => 0x0008,
        State::Unknown(w) => w,
    }
}

/// A device control command (CiA 402-2 table "device control commands").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Command {
    /// `0xxx x110`, 0x0006: transitions 2, 6, 8.
    Shutdown,
    /// `0xxx 0111`, 0x0007: transition 3; from OperationEnabled this same word is
    /// "disable operation" (transition 5).
    SwitchOn,
    /// `0xxx 1111`, 0x000F: transitions 4, 16 (and 3+4 from ReadyToSwitchOn).
    EnableOperation,
    /// `0xxx xx0x`, 0x0000: transitions 7, 9, 10, 12.
    DisableVoltage,
    /// `0xxx x01x`, 0x0002: transitions 7, 10, 11.
    QuickStop,
    /// Bit 7 rising (0x0080 after a word with bit 7 clear): transition 15.
    FaultReset,
}

impl Command {
    /// The controlword a master sends for this command.
    pub fn controlword(self) -> u16 {
        match self {
            Command::Shutdown => 0x0006,
            Command::SwitchOn => 0x0007,
            Command::EnableOperation => 0x000F,
            Command::DisableVoltage => 0x0000,
            Command::QuickStop => 0x0002,
            Command::FaultReset => 0x0080,
        }
    }
}

/// Decodes controlword `cw` given the previous one (for the fault reset edge).
/// `None` while bit 7 stays set (no command is defined then).
pub fn decode_controlword(previous: u16, cw: u16) -> Option<Command> {
    if cw & 0x0080 != 0 {
        return (previous & 0x0080 == 0).then_some(Command::FaultReset);
    }
    Some(if cw & 0x0002 == 0 {
        Command::DisableVoltage
    } else if cw & 0x0004 == 0 {
        Command::QuickStop
    } else if cw & 0x0001 == 0 {
        Command::Shutdown
    } else if cw & 0x0008 == 0 {
        Command::SwitchOn
    } else {
        Command::EnableOperation
    })
}

/// The state a command leads to from `state`, or `None` when the command causes
/// no transition there. Transition 16 (QuickStopActive → OperationEnabled) is
/// included; a drive whose quick stop option code forbids it must not call this for
/// it. Transitions 1, 13 and 14 are the drive's own, not commands.
pub fn transition(state: State, cmd: Command) -> Option<State> {
    use Command as C;
    use State as S;
    Some(match (state, cmd) {
        (S::SwitchOnDisabled, C::Shutdown) => S::ReadyToSwitchOn,
        (S::ReadyToSwitchOn, C::SwitchOn) => S::SwitchedOn,
        (S::ReadyToSwitchOn, C::EnableOperation) => S::OperationEnabled,
        (S::ReadyToSwitchOn, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled,
        (S::SwitchedOn, C::EnableOperation) => S::OperationEnabled,
        (S::SwitchedOn, C::Shutdown) => S::ReadyToSwitchOn,
        (S::SwitchedOn, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled,
        (S::OperationEnabled, C::SwitchOn) => S::SwitchedOn,
        (S::OperationEnabled, C::Shutdown) => S::ReadyToSwitchOn,
        (S::OperationEnabled, C::DisableVoltage) => S::SwitchOnDisabled,
        (S::OperationEnabled, C::QuickStop) => S::QuickStopActive,
        (S::QuickStopActive, C::DisableVoltage) => S::SwitchOnDisabled,
        (S::QuickStopActive, C::EnableOperation) => S::OperationEnabled,
        (S::Fault, C::FaultReset) => S::SwitchOnDisabled,
        _ => return None,
    })
}

/// The controlword a master sends to bring a drive in `state` toward
/// OperationEnabled, one transition per call: Shutdown, SwitchOn, EnableOperation;
/// from Fault a reset edge (0x0000 then 0x0080, so it alternates with
/// `previous`); from QuickStopActive DisableVoltage (and up again from
/// SwitchOnDisabled); 0x0000 while the drive is busy (NotReadyToSwitchOn,
/// FaultReactionActive, Unknown).
pub fn controlword_toward_enabled(state: State, previous: u16) -> u16 {
    let cmd = match state {
        State::SwitchOnDisabled => Command::Shutdown,
        State::ReadyToSwitchOn => Command::SwitchOn,
        State::SwitchedOn | State::OperationEnabled => Command::EnableOperation,
        State::Fault if previous & 0x0080 == 0 => Command::FaultReset,
        State::Fault
        | State::QuickStopActive
        | State::NotReadyToSwitchOn
        | State::FaultReactionActive
        | State::Unknown(_) => Command::DisableVoltage,
    };
    cmd.controlword()
}

#[cfg(test)]
mod tests {
    use super::*;

    const STATES: [State; 8] = [
        State::NotReadyToSwitchOn,
        State::SwitchOnDisabled,
        State::ReadyToSwitchOn,
        State::SwitchedOn,
        State::OperationEnabled,
        State::QuickStopActive,
        State::FaultReactionActive,
        State::Fault,
    ];

    #[test]
    fn every_state_decodes_from_its_statusword() {
        // The words a typical drive sends, with unrelated bits set (voltage
        // enabled 0x10, remote 0x200, target reached 0x400, CSP following 0x1000,
        // warning 0x80) that the masks must ignore.
        let typical = [
            (0x0000, State::NotReadyToSwitchOn),
            (0x0250, State::SwitchOnDisabled),
            (0x0231, State::ReadyToSwitchOn),
            (0x0233, State::SwitchedOn),
            (0x1637, State::OperationEnabled),
            (0x0217, State::QuickStopActive),
            (0x021F, State::FaultReactionActive),
            (0x0218, State::Fault),
            (0x02B8, State::Fault),
            (0x0020, State::NotReadyToSwitchOn), // bit 5 is "don't care" there
            (0x0060, State::SwitchOnDisabled),   // x1xx 0000: bit 5 is "don't care"
        ];
        for (sw, s) in typical {
            assert_eq!(decode_statusword(sw), s, "statusword 0x{sw:04X}");
        }
        for s in STATES {
            assert_eq!(decode_statusword(encode_statusword(s)), s);
            assert_eq!(
                decode_statusword(encode_statusword(s) | SW_REMOTE | SW_CSP_FOLLOWING),
                s
            );
        }
        assert_eq!(decode_statusword(0x0001), State::Unknown(0x0001));
        assert_eq!(decode_statusword(0x0047), State::Unknown(0x0047));
    }

    #[test]
    fn controlwords_decode() {
        for c in [
            Command::Shutdown,
            Command::SwitchOn,
            Command::EnableOperation,
            Command::DisableVoltage,
            Command::QuickStop,
        ] {
            assert_eq!(decode_controlword(0, c.controlword()), Some(c));
        }
        assert_eq!(
            decode_controlword(0x0000, 0x0080),
            Some(Command::FaultReset)
        );
        assert_eq!(
            decode_controlword(0x0080, 0x0080),
            None,
            "no edge, no reset"
        );
        assert_eq!(
            decode_controlword(0x0006, 0x008F),
            Some(Command::FaultReset)
        );
        // Halt (bit 8) and vendor bits do not change the command.
        assert_eq!(
            decode_controlword(0, 0x010F),
            Some(Command::EnableOperation)
        );
        assert_eq!(decode_controlword(0, 0x0004), Some(Command::DisableVoltage));
    }

    #[test]
    fn transition_table() {
        use Command::*;
        use State::*;
        let path = [
            (SwitchOnDisabled, Shutdown, ReadyToSwitchOn),
            (ReadyToSwitchOn, SwitchOn, SwitchedOn),
            (SwitchedOn, EnableOperation, OperationEnabled),
            (OperationEnabled, SwitchOn, SwitchedOn),
            (SwitchedOn, Shutdown, ReadyToSwitchOn),
            (ReadyToSwitchOn, QuickStop, SwitchOnDisabled),
            (ReadyToSwitchOn, EnableOperation, OperationEnabled),
            (OperationEnabled, Shutdown, ReadyToSwitchOn),
            (OperationEnabled, DisableVoltage, SwitchOnDisabled),
            (SwitchedOn, DisableVoltage, SwitchOnDisabled),
            (OperationEnabled, QuickStop, QuickStopActive),
            (QuickStopActive, DisableVoltage, SwitchOnDisabled),
            (QuickStopActive, EnableOperation, OperationEnabled),
            (Fault, FaultReset, SwitchOnDisabled),
        ];
        for (from, cmd, to) in path {
            assert_eq!(transition(from, cmd), Some(to), "{from:?} + {cmd:?}");
        }
        assert_eq!(transition(SwitchOnDisabled, EnableOperation), None);
        assert_eq!(transition(Fault, EnableOperation), None);
        assert_eq!(transition(NotReadyToSwitchOn, Shutdown), None);
        assert_eq!(transition(FaultReactionActive, FaultReset), None);
    }

    #[test]
    fn master_policy_reaches_operation_enabled() {
        // Drive the table with the master's policy: each reachable state gets to
        // OperationEnabled in a few cycles (QuickStopActive via SwitchOnDisabled,
        // Fault via the reset edge).
        for start in [
            State::SwitchOnDisabled,
            State::ReadyToSwitchOn,
            State::SwitchedOn,
            State::QuickStopActive,
            State::Fault,
        ] {
            let mut s = start;
            let mut prev = 0x0080; // as if a reset was just sent: the edge needs a 0 first
            for _ in 0..8 {
                let cw = controlword_toward_enabled(s, prev);
                if let Some(c) = decode_controlword(prev, cw) {
                    s = transition(s, c).unwrap_or(s);
                }
                prev = cw;
            }
            assert_eq!(s, State::OperationEnabled, "from {start:?}");
        }
        assert_eq!(
            controlword_toward_enabled(State::QuickStopActive, 0x000F),
            0x0000
        );
        assert_eq!(
            controlword_toward_enabled(State::FaultReactionActive, 0x0080),
            0x0000
        );
        assert_eq!(controlword_toward_enabled(State::Fault, 0x0000), 0x0080);
        assert_eq!(controlword_toward_enabled(State::Fault, 0x0080), 0x0000);
    }
}
