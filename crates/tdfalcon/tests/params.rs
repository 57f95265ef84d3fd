//! One test per invalid parameter and per kind of invalid input.

use tdfalcon::agent::{AgentError, AgentParamError, TdFalcon, TdFalconParams};
use tdfalcon::art::{ArtError, ChannelParams, FusionArt, FusionArtParams, ParamError};

fn two(a: ChannelParams) -> FusionArtParams {
    FusionArtParams::new()
        .channel(a)
        .channel(ChannelParams::new(2).gamma(0.5))
}

fn ok_channel() -> ChannelParams {
    ChannelParams::new(2).gamma(0.5)
}

#[test]
fn valid_parameters_pass() {
    assert!(two(ok_channel()).check().is_ok());
}

#[test]
fn no_channels() {
    assert_eq!(FusionArtParams::new().check(), Err(ParamError::NoChannels));
}

#[test]
fn zero_width() {
    let e = two(ChannelParams::new(0).gamma(0.5)).check().unwrap_err();
    assert_eq!(e, ParamError::ZeroWidth { channel: 0 });
    assert_eq!(e.to_string(), "channel 0: width must be at least 1");
}

#[test]
fn widths_over_the_shared_limit_are_refused_before_anything_is_allocated() {
    use tdfalcon::limits::MAX_NETWORK_WIDTH;
    assert!(
        two(ChannelParams::new(MAX_NETWORK_WIDTH - 2).gamma(0.5))
            .check()
            .is_ok()
    );
    let e = two(ChannelParams::new(MAX_NETWORK_WIDTH + 1).gamma(0.5))
        .check()
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "channel 0: width 16777217 is over the limit of 16777216 elements"
    );
    // Each channel within the limit, their sum over it.
    let e = two(ChannelParams::new(MAX_NETWORK_WIDTH - 1).gamma(0.5))
        .check()
        .unwrap_err();
    assert!(e.to_string().contains("add up to more than"), "{e}");
    // The agent's constructor goes through the same check: an absurd size is an error, not
    // an abort on a failed allocation or a capacity-overflow panic.
    for (state_width, actions) in [
        (MAX_NETWORK_WIDTH + 1, 5),
        (18, 1 << 31),
        (1 << 62, 1 << 62),
    ] {
        let e = TdFalcon::new(TdFalconParams::default(), state_width, actions, 1).unwrap_err();
        assert!(e.to_string().contains("over the limit"), "{e}");
    }
}

#[test]
fn alpha_not_positive() {
    for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let e = two(ok_channel().alpha(bad)).check().unwrap_err();
        assert!(matches!(e, ParamError::Alpha { channel: 0, .. }), "{e}");
    }
}

#[test]
fn beta_out_of_range() {
    for bad in [-0.1, 1.1, f32::NAN] {
        let e = two(ok_channel().beta(bad)).check().unwrap_err();
        assert!(matches!(e, ParamError::Beta { channel: 0, .. }), "{e}");
    }
}

#[test]
fn gamma_out_of_range() {
    let e = two(ok_channel().gamma(-0.5)).check().unwrap_err();
    assert!(matches!(e, ParamError::Gamma { channel: 0, .. }), "{e}");
}

#[test]
fn gamma_does_not_sum_to_one() {
    let e = two(ok_channel().gamma(0.6)).check().unwrap_err();
    assert!(matches!(e, ParamError::GammaSum { .. }));
    assert!(e.to_string().contains("sum to 1.1"), "{e}");
    // Within the tolerance is fine.
    assert!(two(ok_channel().gamma(0.5 + 5e-7)).check().is_ok());
}

#[test]
fn vigilance_out_of_range() {
    let e = two(ok_channel().vigilance(1.5)).check().unwrap_err();
    assert_eq!(
        e,
        ParamError::Vigilance {
            channel: 0,
            value: 1.5
        }
    );
}

#[test]
fn tracked_channel_missing() {
    let e = two(ok_channel()).tracked_channel(2).check().unwrap_err();
    assert_eq!(
        e,
        ParamError::TrackedChannel {
            channel: 2,
            count: 2
        }
    );
}

#[test]
fn epsilon_out_of_range() {
    for bad in [0.0, -0.001, 2.0, f32::NAN] {
        let e = two(ok_channel())
            .match_tracking_epsilon(bad)
            .check()
            .unwrap_err();
        assert!(matches!(e, ParamError::Epsilon { .. }));
    }
}

#[test]
fn bad_inputs_are_errors() {
    let net = FusionArt::new(two(ok_channel()).check().unwrap());
    let e = net.choice_values(&[Some(&[0.5, 0.5])]).unwrap_err();
    assert_eq!(
        e,
        ArtError::ChannelCount {
            expected: 2,
            got: 1
        }
    );
    let e = net.choice_values(&[Some(&[0.5]), None]).unwrap_err();
    assert_eq!(
        e,
        ArtError::Width {
            channel: 0,
            expected: 2,
            got: 1
        }
    );
    let e = net
        .choice_values(&[None, Some(&[0.5, f32::NAN])])
        .unwrap_err();
    assert!(matches!(
        e,
        ArtError::Value {
            channel: 1,
            index: 1,
            ..
        }
    ));
    assert_eq!(
        e.to_string(),
        "channel 1, element 1: value NaN is not in [0, 1]"
    );
    let e = net.choice_values(&[Some(&[1.5, 0.0]), None]).unwrap_err();
    assert!(matches!(
        e,
        ArtError::Value {
            channel: 0,
            index: 0,
            ..
        }
    ));
    assert!(matches!(
        net.weights(0, 0),
        Err(ArtError::NoSuchNode { node: 0, count: 0 })
    ));
}

#[test]
fn bad_agent_parameters() {
    type Setter = Box<dyn Fn(&mut TdFalconParams)>;
    let cases: Vec<(&str, Setter)> = vec![
        ("td.learning_rate", Box::new(|p| p.td.learning_rate = 1.5)),
        ("td.discount", Box::new(|p| p.td.discount = -0.1)),
        ("td.initial_q", Box::new(|p| p.td.initial_q = f32::NAN)),
        (
            "exploration.epsilon_start",
            Box::new(|p| p.exploration.epsilon_start = 2.0),
        ),
        (
            "exploration.epsilon_decay",
            Box::new(|p| p.exploration.epsilon_decay = -0.1),
        ),
        (
            "exploration.epsilon_floor",
            Box::new(|p| p.exploration.epsilon_floor = 1.5),
        ),
        (
            "performance.state_vigilance",
            Box::new(|p| p.performance.state_vigilance = Some(1.2)),
        ),
        (
            "performance.action_vigilance",
            Box::new(|p| p.performance.action_vigilance = -1.0),
        ),
        (
            "performance.reward_vigilance",
            Box::new(|p| p.performance.reward_vigilance = 3.0),
        ),
    ];
    for (name, set) in cases {
        let mut p = TdFalconParams::paper();
        set(&mut p);
        match TdFalcon::new(p, 4, 3, 0) {
            Err(AgentError::AgentParams(AgentParamError::OutOfRange { name: n, .. })) => {
                assert_eq!(n, name)
            }
            other => panic!("{name}: expected an out-of-range error, got {other:?}"),
        }
    }
    let mut p = TdFalconParams::paper();
    p.exploration.epsilon_floor = 0.6;
    assert!(matches!(
        TdFalcon::new(p, 4, 3, 0),
        Err(AgentError::AgentParams(
            AgentParamError::EpsilonFloor { .. }
        ))
    ));
    let mut p = TdFalconParams::paper();
    p.reward.gamma = 0.5;
    // Channel parameters are part of TdFalconParams::check (for any width).
    assert!(matches!(
        p.check(),
        Err(AgentParamError::Channel(ParamError::GammaSum { .. }))
    ));
    assert!(matches!(
        TdFalcon::new(p, 4, 3, 0),
        Err(AgentError::AgentParams(AgentParamError::Channel(
            ParamError::GammaSum { .. }
        )))
    ));
    assert!(matches!(
        TdFalcon::new(TdFalconParams::paper(), 0, 3, 0),
        Err(AgentError::Params(ParamError::ZeroWidth { channel: 0 }))
    ));
}
