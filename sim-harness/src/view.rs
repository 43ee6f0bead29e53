//! `sim-harness view`: a recording as one self-contained HTML page, a 3D replay in the
//! browser.
//!
//! The page is `assets/viewer.html` with `assets/viewer.js` inlined and the recordings
//! embedded as one JSON object: per recording its links (boxes, colours), joints, pushes,
//! start, end and metrics, and its frames packed into little-endian binary, base64 text:
//!
//! | section  | type | per frame                  | unit                                 |
//! |----------|------|----------------------------|--------------------------------------|
//! | `t`      | f32  | 1                          | s                                    |
//! | `pos`    | i32  | links × 3                  | [`POS_UNIT_M`] (0.1 mm)              |
//! | `quat`   | i16  | links × 4                  | 1/32767                              |
//! | `ang`    | i16  | joints × 3 (goal, present, motor) | [`ANG_UNIT_RAD`] (0.1 mrad, 0.006°) |
//! | `contact`| u8   | ⌈links / 8⌉ (bit l: link l touches the floor) | –                 |
//!
//! The quantisation keeps the pose within 0.05 mm and the angles within 0.05 mrad, far
//! below what the page can show (the AX-12's own position unit is 5.1 mrad). The page
//! stays under [`MAX_PAGE_BYTES`]: when the frames would not fit, every n-th frame is kept
//! (and always the last, the moment of the end); the page says so.
//!
//! No library is embedded: the renderer is ~1000 lines of hand-written WebGL 2 (boxes,
//! floor, shadows, arrows), so the page needs nothing from the network and the build
//! needs no node or npm.

use base64::Engine as _;
use serde::{Deserialize, Serialize};

use crate::episode::Metrics;
use crate::record::{PushEvent, Recording};

/// A page must stay below this size, bytes (the bound for a 120 s episode).
pub const MAX_PAGE_BYTES: usize = 5_000_000;
/// The unit of the packed positions, m.
pub const POS_UNIT_M: f64 = 1e-4;
/// The unit of the packed joint angles, rad (i16: ±3.2767 rad, beyond the AX-12's ±2.62).
pub const ANG_UNIT_RAD: f64 = 1e-4;

const TEMPLATE: &str = include_str!("../assets/viewer.html");
const SCRIPT: &str = include_str!("../assets/viewer.js");
/// Where the template takes the script and the data.
const SCRIPT_SLOT: &str = "/*__VIEWER_JS__*/";
const DATA_SLOT: &str = "__VIEWER_DATA__";
/// Room kept for the JSON around the packed frames (names, boxes, pushes, metrics), bytes.
const META_RESERVE: usize = 200_000;

/// Why a page cannot be made.
#[derive(Debug, Clone, PartialEq)]
pub enum ViewError {
    /// A recording has no frames.
    Empty(String),
    /// Even one frame in a thousand would not fit in [`MAX_PAGE_BYTES`].
    TooLarge(usize),
    /// Not a page made by this module (for [`read_page`]): the message says what is wrong.
    NotAPage(&'static str),
}

impl core::fmt::Display for ViewError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ViewError::Empty(name) => write!(f, "the recording {name} has no frames"),
            ViewError::TooLarge(n) => write!(
                f,
                "the recordings do not fit in {MAX_PAGE_BYTES} bytes even decimated ({n} bytes)"
            ),
            ViewError::NotAPage(m) => write!(f, "not a viewer page: {m}"),
        }
    }
}

impl std::error::Error for ViewError {}

/// One recording for the page, with the name it is shown under (e.g. its file name).
#[derive(Clone, Copy, Debug)]
pub struct Track<'a> {
    /// Shown in the page's header and legend.
    pub name: &'a str,
    /// The recording.
    pub recording: &'a Recording,
}

/// A link as the page gets it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PageLink {
    /// The URDF link name.
    pub name: String,
    /// Boxes: `[cx, cy, cz, hx, hy, hz]` in the link frame, m.
    pub boxes: Vec<[f32; 6]>,
    /// Display colour, RGB in [0, 1].
    pub colour: [f32; 3],
}

/// Byte offsets of the packed sections.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    /// Times.
    pub t: usize,
    /// Positions.
    pub pos: usize,
    /// Quaternions.
    pub quat: usize,
    /// Joint angles.
    pub ang: usize,
    /// Contact bits.
    pub contact: usize,
    /// Bytes of contact bits per frame.
    pub contact_bytes: usize,
    /// Total bytes.
    pub len: usize,
}

/// One recording as the page gets it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PageTrack {
    /// Shown name.
    pub name: String,
    /// Frames in the page.
    pub frames: usize,
    /// Frames in the recording (before decimation).
    pub frames_recorded: usize,
    /// Every how many recorded frames the page keeps one.
    pub stride: usize,
    /// The recording's time between frames, s.
    pub every_s: f64,
    /// Links, in pose order.
    pub links: Vec<PageLink>,
    /// Index of the torso link.
    pub torso: usize,
    /// Indices of the right and left foot links.
    pub feet: [usize; 2],
    /// Servo joint names (empty for a version 1 recording).
    pub joints: Vec<String>,
    /// Pushes.
    pub pushes: Vec<PushEvent>,
    /// Start of the controller run, s.
    pub run_start_s: Option<f64>,
    /// End of the episode, s.
    pub end_s: Option<f64>,
    /// The episode's metrics.
    pub metrics: Option<Metrics>,
    /// Section offsets in `data`.
    pub layout: Layout,
    /// The packed frames, base64.
    pub data: String,
}

/// Everything the page shows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PageData {
    /// `sim-harness-view`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// [`POS_UNIT_M`].
    pub pos_unit_m: f64,
    /// [`ANG_UNIT_RAD`].
    pub ang_unit_rad: f64,
    /// The main recording first, then the ghost.
    pub tracks: Vec<PageTrack>,
}

/// The colour of a link by its name: right leg blue, left leg red (as the filmstrip), arms
/// lighter, torso and head slate.
fn colour_of(name: &str) -> [f32; 3] {
    const LEG: [&str; 6] = ["hip_yaw", "hip_roll", "thigh", "shank", "ankle", "foot"];
    let leg = LEG.iter().any(|p| name.ends_with(p));
    match (name.starts_with("r_"), name.starts_with("l_"), leg) {
        (true, _, true) => [0.16, 0.40, 0.86],
        (_, true, true) => [0.86, 0.20, 0.16],
        (true, _, false) => [0.55, 0.68, 0.92],
        (_, true, false) => [0.94, 0.58, 0.52],
        _ => [0.30, 0.33, 0.40],
    }
}

fn layout(frames: usize, links: usize, joints: usize) -> Layout {
    let contact_bytes = links.div_ceil(8);
    let t = 0;
    let pos = t + 4 * frames;
    let quat = pos + 12 * frames * links;
    let ang = quat + 8 * frames * links;
    let contact = ang + 6 * frames * joints;
    Layout {
        t,
        pos,
        quat,
        ang,
        contact,
        contact_bytes,
        len: contact + contact_bytes * frames,
    }
}

/// The frames kept with `stride`: 0, stride, 2·stride, … and the last.
fn picks(n: usize, stride: usize) -> Vec<usize> {
    let mut p: Vec<usize> = (0..n).step_by(stride.max(1)).collect();
    if n > 0 && p.last() != Some(&(n - 1)) {
        p.push(n - 1);
    }
    p
}

fn quantise(x: f64, unit: f64, lo: f64, hi: f64) -> f64 {
    (x / unit).round().clamp(lo, hi)
}

fn pack(rec: &Recording, frames: &[usize]) -> (Layout, Vec<u8>) {
    let links = rec.links.len();
    let joints = rec.joints.len();
    let has_angles = rec
        .frames
        .iter()
        .all(|f| f.goal.len() == joints && f.present.len() == joints && f.motor.len() == joints);
    let joints = if has_angles { joints } else { 0 };
    let lay = layout(frames.len(), links, joints);
    let mut out = vec![0u8; lay.len];
    fn put(out: &mut [u8], at: usize, b: &[u8]) {
        out[at..at + b.len()].copy_from_slice(b);
    }
    for (i, &fi) in frames.iter().enumerate() {
        let f = &rec.frames[fi];
        put(&mut out, lay.t + 4 * i, &(f.t_s as f32).to_le_bytes());
        for (l, p) in f.poses.iter().enumerate() {
            for (c, &x) in p[..3].iter().enumerate() {
                let v = quantise(f64::from(x), POS_UNIT_M, -2.0e9, 2.0e9) as i32;
                put(
                    &mut out,
                    lay.pos + 4 * (3 * (i * links + l) + c),
                    &v.to_le_bytes(),
                );
            }
            for (c, &x) in p[3..].iter().enumerate() {
                let v = quantise(f64::from(x), 1.0 / 32767.0, -32767.0, 32767.0) as i16;
                put(
                    &mut out,
                    lay.quat + 2 * (4 * (i * links + l) + c),
                    &v.to_le_bytes(),
                );
            }
        }
        if joints > 0 {
            for (s, series) in [&f.goal, &f.present, &f.motor].into_iter().enumerate() {
                for (j, &a) in series.iter().enumerate() {
                    let v = quantise(f64::from(a), ANG_UNIT_RAD, -32767.0, 32767.0) as i16;
                    put(
                        &mut out,
                        lay.ang + 2 * ((i * 3 + s) * joints + j),
                        &v.to_le_bytes(),
                    );
                }
            }
        }
        for &l in &f.contacts {
            if l < links {
                out[lay.contact + i * lay.contact_bytes + l / 8] |= 1 << (l % 8);
            }
        }
    }
    (lay, out)
}

fn page_track(track: &Track, stride: usize) -> PageTrack {
    let rec = track.recording;
    let frames = picks(rec.frames.len(), stride);
    let (lay, bytes) = pack(rec, &frames);
    let index = |name: &str| rec.links.iter().position(|l| l.name == name);
    let torso = index("torso").unwrap_or(0);
    let joints = if lay.contact > lay.ang {
        rec.joints.clone()
    } else {
        Vec::new()
    };
    PageTrack {
        name: track.name.to_string(),
        frames: frames.len(),
        frames_recorded: rec.frames.len(),
        stride,
        every_s: rec.every_s,
        links: rec
            .links
            .iter()
            .map(|l| PageLink {
                name: l.name.clone(),
                boxes: l
                    .boxes
                    .iter()
                    .map(|b| {
                        let (c, h) = (b.centre, b.half_extents);
                        [c[0], c[1], c[2], h[0], h[1], h[2]]
                    })
                    .collect(),
                colour: colour_of(&l.name),
            })
            .collect(),
        torso,
        feet: [
            index("r_foot").unwrap_or(torso),
            index("l_foot").unwrap_or(torso),
        ],
        joints,
        pushes: rec.pushes.clone(),
        run_start_s: rec.run_start_s,
        end_s: rec.end_s,
        metrics: rec.metrics.clone(),
        layout: lay,
        data: base64::engine::general_purpose::STANDARD.encode(bytes),
    }
}

/// The page's data for `tracks` (the first is the main recording, a second one the
/// ghost), decimated to fit the page in [`MAX_PAGE_BYTES`].
pub fn page_data(tracks: &[Track]) -> Result<PageData, ViewError> {
    for t in tracks {
        if t.recording.frames.is_empty() {
            return Err(ViewError::Empty(t.name.to_string()));
        }
    }
    let budget = MAX_PAGE_BYTES.saturating_sub(TEMPLATE.len() + SCRIPT.len() + META_RESERVE);
    // base64 makes 4 characters of 3 bytes.
    let size = |stride: usize| -> usize {
        tracks
            .iter()
            .map(|t| {
                let r = t.recording;
                let n = picks(r.frames.len(), stride).len();
                layout(n, r.links.len(), r.joints.len()).len.div_ceil(3) * 4
            })
            .sum()
    };
    let mut stride = 1;
    while size(stride) > budget {
        stride += 1;
        if stride > 1000 {
            return Err(ViewError::TooLarge(size(1000)));
        }
    }
    Ok(PageData {
        format: "sim-harness-view".into(),
        version: 1,
        pos_unit_m: POS_UNIT_M,
        ang_unit_rad: ANG_UNIT_RAD,
        tracks: tracks.iter().map(|t| page_track(t, stride)).collect(),
    })
}

/// The HTML page for `tracks`: one self-contained file.
pub fn page(tracks: &[Track]) -> Result<String, ViewError> {
    let data = page_data(tracks)?;
    // Plain numbers, strings and arrays: serialising cannot fail. `</` is escaped so the
    // JSON cannot end its <script> element.
    let json = serde_json::to_string(&data)
        .unwrap_or_default()
        .replace("</", "<\\/");
    let title = tracks.first().map_or("", |t| t.name);
    let html = TEMPLATE
        .replacen("__VIEWER_TITLE__", &html_escape(title), 1)
        .replacen(SCRIPT_SLOT, SCRIPT, 1)
        .replacen(DATA_SLOT, &json, 1);
    Ok(html)
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Reads the data back out of a page made by [`page`] (for tests and tools).
pub fn read_page(html: &str) -> Result<PageData, ViewError> {
    let start_tag = "<script id=\"viewer-data\" type=\"application/json\">";
    let start = html
        .find(start_tag)
        .ok_or(ViewError::NotAPage("no viewer-data element"))?
        + start_tag.len();
    let len = html[start..]
        .find("</script>")
        .ok_or(ViewError::NotAPage("the data element does not end"))?;
    let json = html[start..start + len].replace("<\\/", "</");
    serde_json::from_str(&json).map_err(|_| ViewError::NotAPage("the data is not valid JSON"))
}

/// One decoded frame of a [`PageTrack`].
#[derive(Clone, Debug, PartialEq)]
pub struct DecodedFrame {
    /// Time, s.
    pub t_s: f32,
    /// Per link `[x, y, z, qx, qy, qz, qw]`.
    pub poses: Vec<[f32; 7]>,
    /// Per joint goal, present, motor angles, rad (empty without joints).
    pub angles: [Vec<f32>; 3],
    /// Links touching the floor, ascending.
    pub contacts: Vec<usize>,
}

impl PageTrack {
    /// Decodes the packed frames, as the page's script does.
    pub fn decode(&self) -> Result<Vec<DecodedFrame>, ViewError> {
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(&self.data)
            .map_err(|_| ViewError::NotAPage("the frames are not base64"))?;
        let lay = self.layout;
        let (links, joints) = (self.links.len(), self.joints.len());
        if bytes.len() != lay.len || lay != layout(self.frames, links, joints) {
            return Err(ViewError::NotAPage("the frames do not match their layout"));
        }
        let f32_at = |at: usize| {
            f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
        };
        let i32_at = |at: usize| {
            i32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
        };
        let i16_at = |at: usize| i16::from_le_bytes([bytes[at], bytes[at + 1]]);
        Ok((0..self.frames)
            .map(|i| DecodedFrame {
                t_s: f32_at(lay.t + 4 * i),
                poses: (0..links)
                    .map(|l| {
                        let mut p = [0.0f32; 7];
                        for (c, x) in p[..3].iter_mut().enumerate() {
                            *x = (f64::from(i32_at(lay.pos + 4 * (3 * (i * links + l) + c)))
                                * POS_UNIT_M) as f32;
                        }
                        for (c, x) in p[3..].iter_mut().enumerate() {
                            *x = f32::from(i16_at(lay.quat + 2 * (4 * (i * links + l) + c)))
                                / 32767.0;
                        }
                        p
                    })
                    .collect(),
                angles: [0, 1, 2].map(|s| {
                    (0..joints)
                        .map(|j| {
                            (f64::from(i16_at(lay.ang + 2 * ((i * 3 + s) * joints + j)))
                                * ANG_UNIT_RAD) as f32
                        })
                        .collect()
                }),
                contacts: (0..links)
                    .filter(|l| {
                        bytes[lay.contact + i * lay.contact_bytes + l / 8] & (1 << (l % 8)) != 0
                    })
                    .collect(),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{EpisodeConfig, NoiseLevel, run_episode_recorded};
    use crate::record::Frame;

    fn walk(seconds: f64, every_s: f64) -> Recording {
        let mut cfg = EpisodeConfig::with_noise(NoiseLevel::Strong);
        cfg.duration_s = seconds;
        let genome = crate::gaits::marching();
        match run_episode_recorded(&genome, &cfg, 7, every_s) {
            Ok((_, r)) => r,
            Err(e) => panic!("the episode does not run: {e}"),
        }
    }

    /// A recording of `seconds` at `every_s` made of one real frame moved along x: the
    /// size of a page does not depend on the values.
    fn long(seconds: f64, every_s: f64) -> Recording {
        let mut r = walk(0.1, every_s);
        let f = r.frames[r.frames.len() - 1].clone();
        let n = (seconds / every_s).round() as usize + 1;
        r.frames = (0..n)
            .map(|i| {
                let mut g = f.clone();
                g.t_s = i as f64 * every_s;
                for p in &mut g.poses {
                    p[0] += 0.0001 * i as f32;
                }
                g
            })
            .collect();
        r
    }

    #[test]
    fn the_page_data_decodes_to_the_recording_within_its_quantisation() {
        let rec = walk(3.0, 0.05);
        assert!(!rec.pushes.is_empty(), "strong noise pushes within 3 s");
        assert!(rec.frames.iter().any(|f| !f.contacts.is_empty()));
        let html = page(&[Track {
            name: "walk.json",
            recording: &rec,
        }])
        .unwrap_or_default();
        let data = match read_page(&html) {
            Ok(d) => d,
            Err(e) => panic!("{e}"),
        };
        let t = &data.tracks[0];
        assert_eq!(
            (t.frames, t.frames_recorded, t.stride),
            (rec.frames.len(), rec.frames.len(), 1)
        );
        assert_eq!(t.joints, rec.joints);
        assert_eq!(t.joints.len(), 19);
        assert_eq!(t.pushes, rec.pushes);
        assert_eq!(t.metrics, rec.metrics);
        assert_eq!((t.run_start_s, t.end_s), (rec.run_start_s, rec.end_s));
        assert_eq!(t.links.len(), rec.links.len());
        assert_eq!(t.links[t.torso].name, "torso");
        let frames = t.decode().unwrap_or_default();
        assert_eq!(frames.len(), rec.frames.len());
        for (d, f) in frames.iter().zip(&rec.frames) {
            assert_eq!(d.t_s, f.t_s as f32);
            assert_eq!(d.contacts, f.contacts);
            for (a, b) in d.poses.iter().zip(&f.poses) {
                for c in 0..3 {
                    assert!((a[c] - b[c]).abs() <= 0.5e-4 + 1e-6, "{a:?} {b:?}");
                }
                for c in 3..7 {
                    assert!((a[c] - b[c]).abs() <= 0.5 / 32767.0 + 1e-6, "{a:?} {b:?}");
                }
            }
            for (s, series) in [&f.goal, &f.present, &f.motor].into_iter().enumerate() {
                assert_eq!(d.angles[s].len(), 19);
                for (a, b) in d.angles[s].iter().zip(series) {
                    assert!((a - b).abs() <= 0.5e-4 + 1e-6, "{a} {b}");
                }
            }
        }
    }

    #[test]
    fn a_version_1_recording_makes_a_page_without_joints() {
        let mut rec = walk(0.2, 0.05);
        rec.version = 1;
        rec.joints.clear();
        for f in &mut rec.frames {
            *f = Frame {
                t_s: f.t_s,
                poses: f.poses.clone(),
                ..Frame::default()
            };
        }
        let old = Recording::from_json(&rec.to_json()).unwrap_or_default();
        assert_eq!(old.frames.len(), rec.frames.len());
        let data = page_data(&[Track {
            name: "v1",
            recording: &old,
        }])
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(data.tracks[0].joints.is_empty());
        assert_eq!(
            data.tracks[0].decode().unwrap_or_default().len(),
            rec.frames.len()
        );
    }

    #[test]
    fn a_120_s_episode_and_its_ghost_fit_in_5_mb_at_full_rate() {
        let rec = long(120.0, 0.05);
        let one = [Track {
            name: "a",
            recording: &rec,
        }];
        let html = page(&one).unwrap_or_default();
        assert!(html.len() < MAX_PAGE_BYTES, "{} bytes", html.len());
        assert_eq!(read_page(&html).map(|d| d.tracks[0].stride).ok(), Some(1));
        let two = [
            one[0],
            Track {
                name: "b",
                recording: &rec,
            },
        ];
        let html = page(&two).unwrap_or_default();
        assert!(html.len() < MAX_PAGE_BYTES, "{} bytes", html.len());
        assert_eq!(read_page(&html).map(|d| d.tracks[1].stride).ok(), Some(1));
    }

    #[test]
    fn a_recording_of_every_step_is_decimated_below_5_mb_keeping_the_last_frame() {
        let rec = long(120.0, 1.0 / 120.0);
        let tracks = [
            Track {
                name: "a",
                recording: &rec,
            },
            Track {
                name: "b",
                recording: &rec,
            },
        ];
        let html = page(&tracks).unwrap_or_default();
        assert!(html.len() < MAX_PAGE_BYTES, "{} bytes", html.len());
        assert!(
            html.len() > MAX_PAGE_BYTES / 2,
            "{} bytes: decimated too far",
            html.len()
        );
        let data = read_page(&html).unwrap_or_else(|e| panic!("{e}"));
        let t = &data.tracks[0];
        assert!(t.stride > 1);
        assert_eq!(
            t.frames,
            rec.frames.len().div_ceil(t.stride)
                + usize::from((rec.frames.len() - 1) % t.stride != 0)
        );
        let frames = t.decode().unwrap_or_default();
        assert_eq!(
            frames.last().map(|f| f.t_s),
            rec.frames.last().map(|f| f.t_s as f32)
        );
    }

    #[test]
    fn the_last_frame_of_a_recording_is_the_moment_the_run_ended() {
        // Strong pushes three times as hard: the marching gait falls within a second.
        let mut cfg = EpisodeConfig::with_noise(NoiseLevel::Strong);
        cfg.noise = cfg.noise.with_push_scale(3.0);
        cfg.duration_s = 6.0;
        let (m, rec) = run_episode_recorded(&crate::gaits::marching(), &cfg, 2, 0.05)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(m.aborted.is_some_and(|a| a.is_fall()), "{m:?}");
        let last = rec.frames.last().map(|f| f.t_s);
        assert_eq!(last, rec.end_s);
        let start = rec.run_start_s.unwrap_or(f64::NAN);
        assert!((start + m.survived_s - last.unwrap_or(0.0)).abs() < 1e-6);
        // Between recorded frames: the 0.05 s grid does not hold the end.
        assert!(((last.unwrap_or(0.0) / 0.05).round() * 0.05 - last.unwrap_or(0.0)).abs() > 1e-6);
    }

    #[test]
    fn an_empty_recording_is_refused() {
        let rec = Recording::default();
        let e = page(&[Track {
            name: "empty.json",
            recording: &rec,
        }]);
        assert_eq!(e, Err(ViewError::Empty("empty.json".into())));
    }

    #[test]
    fn a_page_is_one_file_that_names_no_outside_resource() {
        let rec = walk(0.2, 0.05);
        let html = page(&[Track {
            name: "<walk>.json",
            recording: &rec,
        }])
        .unwrap_or_default();
        assert!(html.starts_with("<!DOCTYPE html>"));
        for outside in ["http://", "https://", "src=", "href=", "import ", "fetch("] {
            assert!(!html.contains(outside), "the page names {outside}");
        }
        assert!(html.contains("&lt;walk&gt;.json"));
        assert!(!html.contains(SCRIPT_SLOT) && !html.contains(DATA_SLOT));
    }
}
