//! The viewer layout sent with every recording: the 3D bed large on the left; on the right the
//! run's results (a short document: the bed, the effective conductivity and the heat path shares),
//! the particle temperatures, the contacts per particle, the kinetic energy and the text log.

use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial3DView, TextDocumentView, TextLogView, TimePanel,
    TimeSeriesView, Vertical,
};

use crate::names::{RESULTS_ENTITY, STEP_TIMELINE, TEXT_ENTITY};

/// The layout (blueprint) of a thermobed recording. Entity paths are those the `thermobed` binary
/// logs: `bed/**` (particles, box, layers, heat network), `results`, `thermal/**`, `stats/**` and
/// `log`.
pub fn thermobed_layout() -> Blueprint {
    let right = Vertical::new([
        TextDocumentView::new("results").with_origin(format!("/{RESULTS_ENTITY}")).into(),
        TimeSeriesView::new("particle temperature [K]").with_origin("/stats/temperature").into(),
        TimeSeriesView::new("contacts per particle [-]").with_origin("/stats/coordination_number").into(),
        TimeSeriesView::new("kinetic energy [J]").with_origin("/stats/kinetic_energy_j").into(),
        TextLogView::new("log").with_origin(format!("/{TEXT_ENTITY}")).into(),
    ])
    .with_row_shares([2.0, 1.0, 1.0, 1.0, 1.6]);
    // The heat network (one strip per link, coloured by its heat flow) is left out of the view: over
    // the particles it hides them. Tick it on in the viewer's blueprint panel to see it.
    let bed = Spatial3DView::new("bed").with_origin("/bed").with_contents(["+ /bed/**", "- /bed/heat_network/**"]);
    let root = Horizontal::new([bed.into(), right.into()]).with_column_shares([2.4, 1.0]);
    Blueprint::new(root)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(TimePanel::new().with_state(PanelState::Expanded).with_timeline(STEP_TIMELINE))
}
