//! Each check of the validator on a message the world could have sent, changed in one way.

use super::*;
use crate::protocol::coordinator_to_agent::Detection;

fn run() -> RunView {
    let cfg = ModelConfig { agents: 3, horizon: 10, sense_radius: Some(2.0), ..ModelConfig::default() };
    RunView::new(1, Grid::new(6, 8), &cfg)
}

fn obs(tick: u32, own: Cell) -> Observation {
    Observation { tick, own, detections: vec![], links: vec![0, 2], estimation: true, new_prior: None }
}

#[test]
fn a_world_like_observation_passes() {
    let mut o = obs(3, Cell::new(2, 2));
    o.detections = vec![Detection { robot: 0, cells: vec![Cell::new(0, 2), Cell::new(2, 4)] }];
    assert_eq!(observation(&run(), &o, 3, Cell::new(1, 1)), Ok(()));
    assert_eq!(observation(&run(), &obs(0, Cell::new(5, 7)), 0, Cell::new(5, 7)), Ok(()));
}

#[test]
fn each_defect_of_an_observation_is_named() {
    let r = run();
    let at = |o: &Observation| observation(&r, o, 3, Cell::new(2, 2)).unwrap_err().reason();
    assert_eq!(at(&obs(4, Cell::new(2, 2))), "wrong_tick_observation");
    assert_eq!(
        observation(&r, &obs(10, Cell::new(2, 2)), 10, Cell::new(2, 2)).unwrap_err().reason(),
        "observation_past_horizon"
    );
    assert_eq!(at(&obs(3, Cell::new(6, 2))), "own_cell_off_grid");
    assert_eq!(at(&obs(3, Cell::new(2, 4))), "own_cell_teleport");
    assert_eq!(
        observation(&r, &obs(0, Cell::new(0, 1)), 0, Cell::new(0, 0)).unwrap_err().reason(),
        "own_cell_teleport"
    );
    let mut o = obs(3, Cell::new(2, 2));
    o.links = vec![1];
    assert_eq!(at(&o), "bad_links", "a link to itself");
    o.links = vec![0, 3];
    assert!(matches!(observation(&r, &o, 3, Cell::new(2, 2)), Err(Invalid::BadLink { robot: 3, agents: 3 })));
    o.links = vec![2, 0];
    assert_eq!(at(&o), "bad_links");
    let mut o = obs(3, Cell::new(2, 2));
    o.detections = vec![Detection { robot: 7, cells: vec![Cell::new(2, 3)] }];
    assert_eq!(at(&o), "bad_detections");
    o.detections = vec![Detection { robot: 0, cells: vec![Cell::new(5, 5)] }];
    assert_eq!(at(&o), "bad_detection_cells", "outside the disk");
    o.detections = vec![Detection { robot: 0, cells: vec![Cell::new(2, 3), Cell::new(2, 3)] }];
    assert_eq!(at(&o), "bad_detection_cells", "repeated cell");
    let mut o = obs(3, Cell::new(2, 2));
    o.new_prior = Some(crate::field::Field::zeros(3, 3));
    assert_eq!(at(&o), "bad_prior");
}

#[test]
fn histories_setups_and_acts() {
    let r = run();
    let h = |sender, history| HistoryMsg { sender, tick: 0, history };
    let good = CompactHistory::encode(&[Cell::new(0, 0), Cell::new(0, 1), Cell::new(1, 1)]);
    assert_eq!(history(&r, &h(0, good.clone())), Ok(()));
    assert_eq!(history(&r, &h(1, good.clone())).unwrap_err().reason(), "unknown_sender");
    assert_eq!(history(&r, &h(3, good.clone())).unwrap_err().reason(), "unknown_sender");
    let padded = CompactHistory { codes: vec![0; 1000], ..good };
    assert_eq!(history(&r, &h(2, padded)).unwrap_err().reason(), "malformed_history");

    assert_eq!(agent_msg(&AgentMsg::Act { robot: 2, tick: 0, action: 7 }, 3), Ok(()));
    assert_eq!(agent_msg(&AgentMsg::Act { robot: 2, tick: 0, action: 8 }, 3).unwrap_err().reason(), "bad_action");
    assert_eq!(agent_msg(&AgentMsg::Ready { robot: 3, build: 0 }, 3).unwrap_err().reason(), "unknown_robot");

    let s = Setup {
        run_seed: 1,
        config: ModelConfig { agents: 2, ..ModelConfig::default() },
        prior: crate::field::Field::zeros(5, 5),
        starts: vec![Cell::new(0, 0), Cell::new(4, 4)],
        controller: "greedy".into(),
        lookahead: Default::default(),
    };
    assert_eq!(setup(1, &s), Ok(()));
    assert!(setup(2, &s).is_err());
    assert!(setup(0, &Setup { starts: vec![Cell::new(0, 0), Cell::new(5, 0)], ..s.clone() }).is_err());
    assert!(setup(0, &Setup { starts: vec![Cell::new(0, 0)], ..s.clone() }).is_err());
    assert!(setup(0, &Setup { controller: "x".repeat(65), ..s }).is_err());
}
