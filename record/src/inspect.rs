//! Reading an `.rrd` back with rerun's own decoder: what entities, rows, instances and timelines
//! it holds. Used by the tests; handy to check a recording without a viewer.

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;

use anyhow::{Context, Result};
use re_log_encoding::DecoderApp;
use rerun::external::arrow::array::Array;
use rerun::log::{Chunk, LogMsg};

/// One component of one entity.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ComponentSummary {
    /// Rerun component type, e.g. `rerun.components.HalfSize3D` (empty for untyped values).
    pub component_type: String,
    /// Instance count of each non-empty row, in file order.
    pub instances: Vec<usize>,
}

/// One entity of a recording.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EntitySummary {
    /// Rows logged as static (timeless).
    pub static_rows: usize,
    /// Rows logged on timelines.
    pub temporal_rows: usize,
    /// Components by identifier, e.g. `Ellipsoids3D:centers`.
    pub components: BTreeMap<String, ComponentSummary>,
    /// Distinct times per timeline (sequence numbers, or nanoseconds for durations).
    pub times: BTreeMap<String, BTreeSet<i64>>,
}

/// Contents of a recording (the data store; of the blueprint only its size).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RrdSummary {
    /// Application ids of the recordings in the file.
    pub application_ids: BTreeSet<String>,
    /// Number of data chunks.
    pub chunks: usize,
    /// Number of chunks of the viewer layout (blueprint) sent with the recording.
    pub blueprint_chunks: usize,
    /// Timeline name → kind (`Sequence`, `DurationNs`, `TimestampNs`).
    pub timelines: BTreeMap<String, String>,
    pub entities: BTreeMap<String, EntitySummary>,
}

impl RrdSummary {
    /// The entity at `path` (written without the leading `/`).
    pub fn entity(&self, path: &str) -> Option<&EntitySummary> {
        self.entities.get(&format!("/{}", path.trim_start_matches('/')))
    }
}

/// Decode the `.rrd` at `path` and summarise it. Errors on files rerun cannot decode.
pub fn summarize(path: &Path) -> Result<RrdSummary> {
    let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut out = RrdSummary::default();
    let decoder =
        DecoderApp::decode_eager(BufReader::new(file)).with_context(|| format!("decoding {}", path.display()))?;
    for msg in decoder {
        let msg = msg.with_context(|| format!("decoding {}", path.display()))?;
        let LogMsg::ArrowMsg(store_id, arrow_msg) = msg else {
            continue;
        };
        if store_id.kind() != rerun::StoreKind::Recording {
            out.blueprint_chunks += 1;
            continue;
        }
        out.application_ids.insert(store_id.application_id().to_string());
        let chunk = Chunk::from_arrow_msg(&arrow_msg).context("chunk from arrow message")?;
        out.chunks += 1;
        let ent = out.entities.entry(chunk.entity_path().to_string()).or_default();
        if chunk.is_static() {
            ent.static_rows += chunk.num_rows();
        } else {
            ent.temporal_rows += chunk.num_rows();
        }
        for (name, col) in chunk.timelines() {
            out.timelines.insert(name.to_string(), format!("{:?}", col.timeline().typ()));
            ent.times.entry(name.to_string()).or_default().extend(col.times_raw().iter().copied());
        }
        for col in chunk.components().0.values() {
            let c = ent.components.entry(col.descriptor.component.to_string()).or_default();
            c.component_type = col.descriptor.component_type.map(|t| t.to_string()).unwrap_or_default();
            let list = &col.list_array;
            for row in 0..list.len() {
                if list.is_valid(row) {
                    c.instances.push(list.value_length(row) as usize);
                }
            }
        }
    }
    Ok(out)
}
