//! The opened file as the page needs it: the model (shared with every connection's
//! animator), a description for the page, and the geometry laid out for the vertex shader.

use crate::files::FileSet;
use crate::graph::{GraphAsset, GraphInfo};
use marionette_core::compress::{CompressedAsset, CompressionSettings, ErrorEvaluator};
use marionette_core::{ClipEvent, Model, SyncMarkers, NO_PARENT};
use marionette_gltf::Materials;
use marionette_render::geometry::{compute_normals, triangle_list};
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;

/// Why an asset could not be opened (one line, naming the file).
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The importer refused the file.
    #[error("{path}: {reason}")]
    Import {
        /// The file, as given.
        path: String,
        /// The importer's message.
        reason: String,
    },
    /// A `--marker` the clip's sync markers refuse.
    #[error("--marker: {0}")]
    Marker(String),
    /// The graph or inputs file was refused (its parser's `FILE:LINE: …`).
    #[error("{0}")]
    Graph(String),
    /// The extension names no format the viewer reads.
    #[error("{0}: unsupported file type (the viewer reads .gltf, .glb, .bvh, .mcc, .json sprite sheets, .mdd, .pc2)")]
    Unsupported(String),
}

/// An event added to every clip: `NAME@SECONDS` (clip-local time).
#[derive(Clone, Debug, PartialEq)]
pub struct EventSpec {
    /// Event name.
    pub name: String,
    /// Clip-local time, seconds.
    pub time_secs: f64,
}

impl std::str::FromStr for EventSpec {
    type Err = String;
    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let (name, t) = spec
            .rsplit_once('@')
            .ok_or_else(|| format!("--event '{spec}': expected NAME@SECONDS"))?;
        let time_secs: f64 = t
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| format!("--event '{spec}': '{t}' is not a number of seconds"))?;
        Ok(EventSpec {
            name: name.to_string(),
            time_secs,
        })
    }
}

/// A sync marker on one clip: `CLIP:NAME@SECONDS` (clip name or index, clip-local time).
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerSpec {
    /// The clip's name or index.
    pub clip: String,
    /// Marker name.
    pub name: String,
    /// Clip-local time, seconds.
    pub time_secs: f64,
}

impl std::str::FromStr for MarkerSpec {
    type Err = String;
    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let bad = || format!("--marker '{spec}': expected CLIP:NAME@SECONDS");
        let (head, t) = spec.rsplit_once('@').ok_or_else(bad)?;
        let (clip, name) = head.rsplit_once(':').ok_or_else(bad)?;
        if clip.is_empty() || name.is_empty() {
            return Err(bad());
        }
        let time_secs: f64 = t
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| format!("--marker '{spec}': '{t}' is not a number of seconds"))?;
        Ok(MarkerSpec {
            clip: clip.to_string(),
            name: name.to_string(),
            time_secs,
        })
    }
}

/// A sync marker on the timeline.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct MarkerInfo {
    /// Marker name.
    pub name: String,
    /// Clip-local time, seconds.
    pub time_secs: f64,
}

/// One clip as the page lists it.
#[derive(Serialize, Clone, Debug)]
pub struct ClipInfo {
    /// Display name.
    pub name: String,
    /// Last key time, seconds.
    pub duration_secs: f32,
    /// Key rate where the keys sit on a frame grid.
    pub frame_rate_hz: Option<f32>,
    /// Whole frame intervals (`round(duration × rate)`).
    pub frames: Option<u32>,
    /// Events on the clip's timeline (clip-local seconds).
    pub events: Vec<EventInfo>,
    /// Sync markers, in time order, as the clip's [`SyncMarkers`] hold them.
    pub markers: Vec<MarkerInfo>,
}

/// An event marker.
#[derive(Serialize, Clone, Debug)]
pub struct EventInfo {
    /// Event name.
    pub name: String,
    /// Clip-local time, seconds.
    pub time_secs: f64,
}

/// One drawable primitive: where its arrays lie in the geometry blob (byte offsets) and how
/// to shade it.
#[derive(Serialize, Clone, Debug, Default)]
pub struct DrawInfo {
    /// `mesh M primitive P (instance I)`.
    pub label: String,
    /// Vertices.
    pub vertex_count: u32,
    /// Triangle-list indices.
    pub index_count: u32,
    /// Joint the primitive follows when not skinned.
    pub node_joint: u32,
    /// Skin whose palette deforms it.
    pub skin: Option<u32>,
    /// Influences per vertex (a multiple of 4; 0 when not skinned).
    pub per_vertex: u32,
    /// Morph targets.
    pub target_count: u32,
    /// First morph weight of its slot in the weights array.
    pub weight_offset: u32,
    /// Linear RGBA base colour factor.
    pub base_color: [f32; 4],
    /// `/api/image/N` of its base colour texture.
    pub image: Option<usize>,
    /// Byte offsets: positions (vec4 × n), normals (vec4 × n), uvs (vec4 × n).
    pub verts_offset: usize,
    /// Byte offset of the `u32` indices.
    pub indices_offset: usize,
    /// Byte offset of the joint indices (`f32` × n·k) then the weights (`f32` × n·k).
    pub influences_offset: usize,
    /// Byte offset of the morph deltas (vec4 × 2·targets·n: positions then normals per target).
    pub morph_offset: usize,
}

/// A joint as the page draws it.
#[derive(Serialize, Clone, Debug)]
pub struct JointInfo {
    /// Name (may be empty).
    pub name: String,
    /// Parent joint, `None` for a root.
    pub parent: Option<u32>,
}

/// A morph slot (one mesh instance's weights).
#[derive(Serialize, Clone, Debug)]
pub struct MorphInfo {
    /// Mesh name, or `mesh N`.
    pub label: String,
    /// First weight in the weights array.
    pub offset: u32,
    /// Number of weights.
    pub count: u32,
}

/// What `/api/asset` returns for an opened file.
#[derive(Serialize, Clone, Debug, Default)]
pub struct Description {
    /// The file name.
    pub file: String,
    /// `glTF 2.0`, `BVH`, `marionette compressed clip`.
    pub format: String,
    /// The one-line error when the file could not be opened (everything else empty).
    pub error: Option<String>,
    /// Importer warnings.
    pub warnings: Vec<String>,
    /// Clips.
    pub clips: Vec<ClipInfo>,
    /// Joints, parents first.
    pub joints: Vec<JointInfo>,
    /// Joints and bones the skeleton overlay draws: (joint, drawn ancestor).
    pub bones: Vec<(u32, u32)>,
    /// Joints per skin (palettes are concatenated in this order).
    pub skin_joint_counts: Vec<u32>,
    /// Morph weights in all.
    pub weight_count: u32,
    /// Morph slots.
    pub morphs: Vec<MorphInfo>,
    /// Drawable primitives.
    pub draws: Vec<DrawInfo>,
    /// Size of `/api/geometry`, bytes.
    pub geometry_bytes: usize,
    /// Files `/files/` serves (URL-relative names).
    pub files: Vec<String>,
    /// The `--compare` clip, if any.
    pub compare: Option<CompareInfo>,
    /// The sprite sheet, if the file is one (its image is `/api/image/0`).
    pub sprite: Option<SpriteInfo>,
    /// Vertices of the point cache, if the file is one (drawn as points).
    pub point_cache_vertices: Option<u32>,
    /// The `--graph` driving the animator, if any.
    pub graph: Option<GraphInfo>,
}

/// An opened file.
pub struct ViewAsset {
    /// The model every connection animates.
    pub model: Arc<Model>,
    /// The page's description.
    pub description: Description,
    /// Vertex data, little-endian, laid out as [`DrawInfo`] says.
    pub geometry: Vec<u8>,
    /// Encoded base colour images (MIME type, bytes), by glTF image index.
    pub images: Vec<Option<(String, Vec<u8>)>>,
    /// The files `/files/` may serve.
    pub files: FileSet,
    /// Events given on the command line (added to every clip).
    pub events: Vec<EventSpec>,
    /// A compressed clip shown beside its source (`--compare X.mcc`).
    pub comparison: Option<Comparison>,
    /// A sprite sheet (then the model is empty and each clip is a tag).
    pub sprite: Option<SpriteAsset>,
    /// A point cache (then the model is empty and its one clip is the cache).
    pub point_cache: Option<marionette_core::vertex_cache::VertexCache>,
    /// Sync markers given on the command line: (clip, markers).
    pub markers: Vec<(usize, SyncMarkers)>,
    /// A character graph driving every connection's animator (`--graph`).
    pub graph: Option<Arc<GraphAsset>>,
}

/// Frame rate assumed for `.pc2` files, whose header's rate the reader takes from the caller
/// (as `marionette sample --fps`' default).
pub const PC2_FRAME_RATE_HZ: f32 = 24.0;

/// A sprite sheet played as a flipbook by the core's sprite clips.
pub struct SpriteAsset {
    /// The runtime sheet.
    pub sheet: marionette_core::sprite::SpriteSheet,
    /// The tag of each clip the page lists (`None`: every frame in file order).
    pub tags: Vec<Option<String>>,
}

/// What the page needs of a sprite sheet.
#[derive(Serialize, Clone, Debug, Default)]
pub struct SpriteInfo {
    /// Atlas size, pixels.
    pub image_size: [u32; 2],
    /// Each frame's name.
    pub frame_names: Vec<String>,
}

/// A `.mcc` opened beside the source it was compressed from.
pub struct Comparison {
    /// The compressed clip's skeleton and decoded clip, for its own animator.
    pub model: Arc<Model>,
    /// The container (its compressed clip is what the error is measured on).
    pub container: CompressedAsset,
    /// The source clip it was compressed from (same name).
    pub source_clip: usize,
    /// ACL's metric as the file records it (shell, threshold, units).
    pub settings: CompressionSettings,
}

/// What the page shows of a comparison.
#[derive(Serialize, Clone, Debug, Default)]
pub struct CompareInfo {
    /// The `.mcc` file name.
    pub file: String,
    /// Source clip index.
    pub clip: usize,
    /// Error bound the compressor enforced, cm.
    pub threshold_cm: f32,
    /// Virtual-vertex shell distance, cm.
    pub shell_cm: f32,
    /// Largest error the compressor measured (as the file records it), cm.
    pub recorded_max_cm: f32,
    /// Clip-local times of the error curve, seconds (evenly spaced over the clip).
    pub curve_times: Vec<f32>,
    /// Largest joint error at each of `curve_times`, cm.
    pub curve_max_cm: Vec<f32>,
}

/// Most points of an error curve.
pub const MAX_CURVE_POINTS: usize = 2000;

fn ext(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default()
}

impl ViewAsset {
    /// Opens an Aseprite sprite-sheet JSON: each tag is a clip (every frame in file order
    /// when it has none); its image must lie inside `asset_root` (default: its folder).
    fn open_sprite(path: &Path, asset_root: Option<&Path>) -> Result<ViewAsset, LoadError> {
        let shown = path.display().to_string();
        let fail = |reason: String| LoadError::Import {
            path: shown.clone(),
            reason: reason.replace(&format!("{shown}: "), ""),
        };
        let a = marionette_aseprite::load_with_root(path, asset_root)
            .map_err(|e| fail(e.to_string()))?;
        let sheet = a.sheet;
        let mut tags: Vec<Option<String>> =
            sheet.tags().iter().map(|t| Some(t.name.clone())).collect();
        if tags.is_empty() {
            tags.push(None);
        }
        let mut clips = Vec::new();
        for tag in &tags {
            let clip = sheet
                .clip(tag.as_deref())
                .map_err(|e| fail(e.to_string()))?;
            clips.push(ClipInfo {
                name: tag.clone().unwrap_or_else(|| "(all frames)".into()),
                duration_secs: clip.duration_secs() as f32,
                frame_rate_hz: None,
                frames: Some(clip.sequence().len() as u32),
                events: Vec::new(),
                markers: Vec::new(),
            });
        }
        let mut files = FileSet::for_asset(path, asset_root);
        let mut images = Vec::new();
        if let Some(image) = &a.image_path {
            if let Some(name) = image.file_name().and_then(|n| n.to_str()) {
                files.add(name);
                if let Some(bytes) = files.get(name) {
                    images.push(Some(("image/png".to_string(), bytes)));
                }
            }
        }
        let size = sheet.image_size();
        let description = Description {
            file: path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| shown.clone()),
            format: "Aseprite sprite sheet".into(),
            warnings: a.warnings.clone(),
            clips,
            files: files.names(),
            sprite: Some(SpriteInfo {
                image_size: [size.0, size.1],
                frame_names: sheet.frames().iter().map(|f| f.name.clone()).collect(),
            }),
            ..Description::default()
        };
        Ok(ViewAsset {
            model: Arc::new(Model::default()),
            description,
            geometry: Vec::new(),
            images,
            files,
            events: Vec::new(),
            comparison: None,
            sprite: Some(SpriteAsset { sheet, tags }),
            point_cache: None,
            markers: Vec::new(),
            graph: None,
        })
    }

    /// Opens an MDD or PC2 point cache: one clip, its vertices drawn as points.
    fn open_point_cache(path: &Path, asset_root: Option<&Path>) -> Result<ViewAsset, LoadError> {
        let shown = path.display().to_string();
        let (cache, warnings) =
            marionette_pointcache::load_any(path, PC2_FRAME_RATE_HZ).map_err(|e| {
                LoadError::Import {
                    path: shown.clone(),
                    reason: e.to_string(),
                }
            })?;
        let files = FileSet::for_asset(path, asset_root);
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "cache".into());
        let description = Description {
            file: path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| shown.clone()),
            format: "point cache".into(),
            warnings,
            clips: vec![ClipInfo {
                name,
                duration_secs: cache.duration_secs(),
                frame_rate_hz: cache
                    .uniform_step_secs()
                    .filter(|s| *s > 0.0)
                    .map(|s| 1.0 / s),
                frames: Some(cache.frame_count().saturating_sub(1) as u32),
                events: Vec::new(),
                markers: Vec::new(),
            }],
            files: files.names(),
            point_cache_vertices: Some(cache.vertex_count() as u32),
            ..Description::default()
        };
        Ok(ViewAsset {
            model: Arc::new(Model::default()),
            description,
            geometry: Vec::new(),
            images: Vec::new(),
            files,
            events: Vec::new(),
            comparison: None,
            sprite: None,
            point_cache: Some(cache),
            markers: Vec::new(),
            graph: None,
        })
    }

    /// Opens `path` (glTF, BVH, `.mcc` or an Aseprite `.json`); external files of a glTF must lie inside
    /// `asset_root` (default: its own folder), as the importers require.
    pub fn open(
        path: &Path,
        asset_root: Option<&Path>,
        events: &[EventSpec],
    ) -> Result<ViewAsset, LoadError> {
        let shown = path.display().to_string();
        let import = |reason: String| LoadError::Import {
            path: shown.clone(),
            reason: reason.replace(&format!("{shown}: "), ""),
        };
        let file = path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| shown.clone());
        let (format, model, joint_names, clip_names, materials, warnings) = match ext(path).as_str()
        {
            "gltf" | "glb" => {
                let g = marionette_gltf::load_with_root(path, asset_root)
                    .map_err(|e| import(e.to_string()))?;
                let (materials, material_warning) =
                    match marionette_gltf::load_materials_with_root(path, asset_root) {
                        Ok(m) => (Some(m), None),
                        Err(e) => (
                            None,
                            Some(format!("materials not read ({e}); drawing in grey")),
                        ),
                    };
                let names = (0..g.model.skeleton.joint_count())
                    .map(|j| {
                        g.joint_to_node
                            .get(j)
                            .and_then(|&n| g.node_names.get(n).cloned().flatten())
                            .unwrap_or_else(|| {
                                format!("node {}", g.joint_to_node.get(j).unwrap_or(&j))
                            })
                    })
                    .collect();
                let clip_names = g
                    .clip_sources
                    .iter()
                    .enumerate()
                    .map(|(i, c)| c.name.clone().unwrap_or_else(|| format!("clip {i}")))
                    .collect();
                let mut warnings = g.warnings.clone();
                warnings.extend(material_warning);
                if let Some(m) = &materials {
                    warnings.extend(m.warnings.iter().cloned());
                }
                ("glTF 2.0", g.model, names, clip_names, materials, warnings)
            }
            "bvh" => {
                let bvh = marionette_bvh::load(path).map_err(|e| import(e.to_string()))?;
                let stem = path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "bvh".into());
                let model = bvh.to_model(&stem).map_err(|e| import(e.to_string()))?;
                let names = bvh.joints.iter().map(|j| j.name.clone()).collect();
                let clips = vec![stem; model.clips.len()];
                ("BVH", model, names, clips, None, Vec::new())
            }
            "mcc" => {
                let bytes = std::fs::read(path).map_err(|e| import(e.to_string()))?;
                let mcc = marionette_core::compress::CompressedAsset::from_bytes(&bytes)
                    .map_err(|e| import(e.to_string()))?;
                let model = mcc.to_model().map_err(|e| import(e.to_string()))?;
                let names = model.skeleton.names().to_vec();
                let clip_names = mcc
                    .clips
                    .iter()
                    .enumerate()
                    .map(|(i, c)| {
                        if c.name.is_empty() {
                            format!("clip {i}")
                        } else {
                            c.name.clone()
                        }
                    })
                    .collect();
                (
                    "marionette compressed clip",
                    model,
                    names,
                    clip_names,
                    None,
                    Vec::new(),
                )
            }
            "json" => return Self::open_sprite(path, asset_root),
            "mdd" | "pc2" => return Self::open_point_cache(path, asset_root),
            _ => return Err(LoadError::Unsupported(shown)),
        };
        let files = FileSet::for_asset(path, asset_root);
        let mut asset = ViewAsset {
            description: Description {
                file,
                format: format.into(),
                warnings,
                files: files.names(),
                ..Description::default()
            },
            geometry: Vec::new(),
            images: Vec::new(),
            files,
            events: events.to_vec(),
            model: Arc::new(Model::default()),
            comparison: None,
            sprite: None,
            point_cache: None,
            markers: Vec::new(),
            graph: None,
        };
        asset.describe(&model, &joint_names, &clip_names);
        asset.lay_out_geometry(&model, materials.as_ref());
        asset.model = Arc::new(model);
        Ok(asset)
    }

    /// A placeholder for a file that failed to open: the page shows `error`.
    #[must_use]
    pub fn failed(path: &Path, error: &LoadError) -> ViewAsset {
        ViewAsset {
            description: Description {
                file: path
                    .file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                error: Some(error.to_string()),
                ..Description::default()
            },
            model: Arc::new(Model::default()),
            geometry: Vec::new(),
            images: Vec::new(),
            files: FileSet::default(),
            events: Vec::new(),
            comparison: None,
            sprite: None,
            point_cache: None,
            markers: Vec::new(),
            graph: None,
        }
    }

    /// Opens `mcc` as the compressed version of one of this asset's clips (matched by
    /// name): its skeleton must be this model's, and the error curve is measured with the
    /// metric the file records.
    pub fn compare_with(&mut self, mcc: &Path) -> Result<(), LoadError> {
        let shown = mcc.display().to_string();
        let fail = |reason: String| LoadError::Import {
            path: shown.clone(),
            reason,
        };
        let bytes = std::fs::read(mcc).map_err(|e| fail(e.to_string()))?;
        let container = CompressedAsset::from_bytes(&bytes).map_err(|e| fail(e.to_string()))?;
        // The container's first clip is the one compared (`compress --clip NAME --out` writes
        // a container of one clip).
        let entry = &container.clips[0];
        let source = &self.model;
        let names: Vec<&str> = self
            .description
            .clips
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        let source_clip = names
            .iter()
            .position(|n| *n == entry.name)
            .or_else(|| source.clips.iter().position(|c| c.name == entry.name))
            .ok_or_else(|| {
                fail(format!(
                    "its clip '{}' is not among {}'s clips ({})",
                    entry.name,
                    self.description.file,
                    names.join(", ")
                ))
            })?;
        let info = &container.info;
        let settings = CompressionSettings {
            shell_distance_cm: info.shell_distance_cm,
            error_threshold_cm: info.error_threshold_cm,
            units_per_cm: info.units_per_cm,
            ..CompressionSettings::default()
        };
        let clip = &source.clips[source_clip];
        let mut evaluator = ErrorEvaluator::new(clip, &source.skeleton, &entry.clip, &settings)
            .map_err(|e| fail(format!("does not fit {}: {e}", self.description.file)))?;
        let points = (entry.clip.sample_count() as usize * 8).clamp(64, MAX_CURVE_POINTS);
        let mut curve_times = Vec::with_capacity(points);
        let mut curve_max_cm = Vec::with_capacity(points);
        for i in 0..points {
            let t = clip.duration * i as f32 / (points - 1) as f32;
            curve_times.push(t);
            curve_max_cm.push(
                evaluator
                    .max_error_cm_at(t)
                    .map_err(|e| fail(e.to_string()))?,
            );
        }
        let model = container.to_model().map_err(|e| fail(e.to_string()))?;
        self.description.compare = Some(CompareInfo {
            file: mcc
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| shown.clone()),
            clip: source_clip,
            threshold_cm: info.error_threshold_cm,
            shell_cm: info.shell_distance_cm,
            recorded_max_cm: entry.max_error_cm,
            curve_times,
            curve_max_cm,
        });
        self.comparison = Some(Comparison {
            model: Arc::new(model),
            container,
            source_clip,
            settings,
        });
        Ok(())
    }

    /// Sets the sync markers of the clips `specs` name (a clip by name or index); each
    /// clip's set is checked as the animator checks it (times in `[0, duration)`,
    /// distinct) and listed on the timeline in time order.
    pub fn set_markers(&mut self, specs: &[MarkerSpec]) -> Result<(), LoadError> {
        if specs.is_empty() {
            return Ok(());
        }
        if self.sprite.is_some() || self.point_cache.is_some() {
            return Err(LoadError::Marker(
                "sync markers apply to skeletal clips, not to sprite sheets or point caches".into(),
            ));
        }
        let names: Vec<String> = self
            .description
            .clips
            .iter()
            .map(|c| c.name.clone())
            .collect();
        let mut by_clip: Vec<(usize, Vec<(&str, f64)>)> = Vec::new();
        for m in specs {
            let clip = names
                .iter()
                .position(|n| *n == m.clip)
                .or_else(|| m.clip.parse::<usize>().ok().filter(|&i| i < names.len()))
                .ok_or_else(|| {
                    LoadError::Marker(format!(
                        "no clip '{}' (clips: {})",
                        m.clip,
                        names.join(", ")
                    ))
                })?;
            match by_clip.iter_mut().find(|c| c.0 == clip) {
                Some(c) => c.1.push((&m.name, m.time_secs)),
                None => by_clip.push((clip, vec![(&m.name, m.time_secs)])),
            }
        }
        let mut markers = Vec::new();
        for (clip, list) in by_clip {
            let duration = f64::from(self.model.clips[clip].duration);
            let set = SyncMarkers::new(duration, &list)
                .map_err(|e| LoadError::Marker(format!("clip '{}': {e}", names[clip])))?;
            self.description.clips[clip].markers = (0..set.len())
                .map(|k| MarkerInfo {
                    name: set.name(k).to_string(),
                    time_secs: set.time_secs(k),
                })
                .collect();
            markers.push((clip, set));
        }
        self.markers = markers;
        Ok(())
    }

    /// The sync markers set on clips, as the animator's `Rig::set_markers` takes them.
    #[must_use]
    pub fn clip_markers(&self) -> Vec<(usize, Vec<(&str, f64)>)> {
        self.markers
            .iter()
            .map(|(clip, set)| {
                (
                    *clip,
                    (0..set.len())
                        .map(|k| (set.name(k), set.time_secs(k)))
                        .collect(),
                )
            })
            .collect()
    }

    /// Lets `graph` (and its `inputs`) drive the animator; the clips' sync markers are
    /// set on the graph's rig (for `sync = "markers"` transitions).
    pub fn with_graph(&mut self, graph: &Path, inputs: Option<&Path>) -> Result<(), LoadError> {
        if self.sprite.is_some() || self.point_cache.is_some() {
            return Err(LoadError::Graph(format!(
                "{}: a graph drives skeletal clips, not sprite sheets or point caches",
                graph.display()
            )));
        }
        let mut loaded =
            GraphAsset::load(graph, inputs, self.model.clone()).map_err(LoadError::Graph)?;
        if !self.markers.is_empty() {
            let mut rig = (*loaded.graph.rig).clone();
            for (clip, list) in self.clip_markers() {
                rig.set_markers(clip, &list)
                    .map_err(|e| LoadError::Marker(e.to_string()))?;
            }
            loaded.graph.rig = Arc::new(rig);
        }
        self.description.graph = Some(loaded.info.clone());
        self.graph = Some(Arc::new(loaded));
        Ok(())
    }

    /// The events of every clip.
    #[must_use]
    pub fn clip_events(&self) -> Vec<ClipEvent> {
        self.events
            .iter()
            .map(|e| ClipEvent {
                name: e.name.clone(),
                time_secs: e.time_secs,
            })
            .collect()
    }

    fn describe(&mut self, model: &Model, joint_names: &[String], clip_names: &[String]) {
        let d = &mut self.description;
        let parents = model.skeleton.parents();
        d.joints = (0..model.skeleton.joint_count())
            .map(|j| JointInfo {
                name: joint_names.get(j).cloned().unwrap_or_default(),
                parent: (parents[j] != NO_PARENT).then_some(parents[j]),
            })
            .collect();
        let bones = marionette_render::skeleton_bones(model);
        d.bones = bones
            .bones
            .iter()
            .map(|&(c, p)| (c as u32, p as u32))
            .collect();
        d.clips = model
            .clips
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let timing = c.frame_timing();
                ClipInfo {
                    name: clip_names.get(i).cloned().unwrap_or_else(|| c.name.clone()),
                    duration_secs: c.duration,
                    frame_rate_hz: c.frame_rate_hz,
                    frames: timing.map(|t| t.frame_count()),
                    events: self
                        .events
                        .iter()
                        .map(|e| EventInfo {
                            name: e.name.clone(),
                            time_secs: e.time_secs,
                        })
                        .collect(),
                    markers: Vec::new(),
                }
            })
            .collect();
        d.skin_joint_counts = model.skins.iter().map(|s| s.joints.len() as u32).collect();
        d.weight_count = model.rest_weights().len() as u32;
        d.morphs = model
            .instances
            .iter()
            .filter_map(|inst| {
                let slot = &model.morph_slots[inst.morph_slot?];
                Some(MorphInfo {
                    label: model.meshes[inst.mesh].name.clone(),
                    offset: slot.offset,
                    count: slot.count,
                })
            })
            .collect();
        for (i, m) in d.morphs.iter_mut().enumerate() {
            if m.label.is_empty() {
                m.label = format!("mesh instance {i}");
            }
        }
    }

    /// Lays out every primitive as `marionette-render`'s `GpuModel` does (computed normals
    /// where the file has none, triangle lists, influences, morph deltas); what it cannot
    /// draw becomes a warning.
    fn lay_out_geometry(&mut self, model: &Model, materials: Option<&Materials>) {
        let geometry = &mut self.geometry;
        let warnings = &mut self.description.warnings;
        let put_f32 = |g: &mut Vec<u8>, v: f32| g.extend_from_slice(&v.to_le_bytes());
        for (i, inst) in model.instances.iter().enumerate() {
            let mesh = &model.meshes[inst.mesh];
            for (pi, prim) in mesh.primitives.iter().enumerate() {
                let label = format!("mesh {} primitive {pi} (instance {i})", inst.mesh);
                let n = prim.positions.len();
                let tris = match triangle_list(prim) {
                    Ok(Some(t)) if n > 0 => t,
                    Ok(_) => {
                        warnings.push(format!("{label}: no triangles, not drawn"));
                        continue;
                    }
                    Err(e) => {
                        warnings.push(format!("{label}: {e}; not drawn"));
                        continue;
                    }
                };
                let normals = match &prim.normals {
                    Some(v) if v.len() == n => v.clone(),
                    _ => {
                        warnings.push(format!("{label}: no normals, computed from the triangles"));
                        compute_normals(&prim.positions, &tris)
                    }
                };
                let material = materials.map(|m| m.get(inst.mesh, pi)).unwrap_or_default();
                let mut draw = DrawInfo {
                    label: label.clone(),
                    vertex_count: n as u32,
                    index_count: tris.len() as u32,
                    node_joint: inst.joint,
                    base_color: if materials.is_some() {
                        material.base_color_factor
                    } else {
                        [0.7, 0.7, 0.7, 1.0]
                    },
                    ..DrawInfo::default()
                };
                if let (Some(index), Some(image)) =
                    (material.image_index, material.base_color_image.as_ref())
                {
                    if self.images.len() <= index {
                        self.images.resize(index + 1, None);
                    }
                    self.images[index] = Some((image.mime_type.clone(), image.bytes.clone()));
                    draw.image = Some(index);
                }
                draw.verts_offset = geometry.len();
                for p in &prim.positions {
                    for v in [p.x, p.y, p.z, 1.0] {
                        put_f32(geometry, v);
                    }
                }
                for p in &normals {
                    for v in [p.x, p.y, p.z, 0.0] {
                        put_f32(geometry, v);
                    }
                }
                let uvs = material.texcoords.filter(|t| t.len() == n);
                for k in 0..n {
                    let t = uvs.as_ref().map_or([0.0; 2], |t| t[k]);
                    for v in [t[0], t[1], 0.0, 0.0] {
                        put_f32(geometry, v);
                    }
                }
                draw.indices_offset = geometry.len();
                let max = n as u32;
                for &ix in &tris {
                    geometry.extend_from_slice(&ix.min(max.saturating_sub(1)).to_le_bytes());
                }
                draw.influences_offset = geometry.len();
                if let (Some(s), Some(inf)) = (inst.skin, &prim.influences) {
                    let len = model.skins[s].joints.len();
                    if inf.vertex_count() == n
                        && inf
                            .joints
                            .iter()
                            .zip(&inf.weights)
                            .all(|(&j, &w)| w == 0.0 || (j as usize) < len)
                    {
                        draw.skin = Some(s as u32);
                        draw.per_vertex = inf.per_vertex as u32;
                        for &j in &inf.joints {
                            put_f32(geometry, f32::from(j));
                        }
                        for &w in &inf.weights {
                            put_f32(geometry, w);
                        }
                    } else {
                        warnings.push(format!(
                            "{label}: influences do not match the skin; drawn rigidly"
                        ));
                    }
                }
                draw.morph_offset = geometry.len();
                if inst.morph_slot.is_some() {
                    let targets = &prim.morph_targets;
                    draw.target_count = targets.len() as u32;
                    draw.weight_offset = inst.morph_slot.map_or(0, |s| model.morph_slots[s].offset);
                    for t in targets {
                        for d in [&t.position_deltas, &t.normal_deltas] {
                            for k in 0..n {
                                let v = d
                                    .as_ref()
                                    .and_then(|d| d.get(k))
                                    .copied()
                                    .unwrap_or_default();
                                for c in [v.x, v.y, v.z, 0.0] {
                                    put_f32(geometry, c);
                                }
                            }
                        }
                    }
                }
                self.description.draws.push(draw);
            }
        }
        self.description.geometry_bytes = geometry.len();
    }
}
