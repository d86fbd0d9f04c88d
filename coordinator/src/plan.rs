//! A job's render plan: what `dusk-render explain` prints for the job's
//! effective scene (`GET /v1/jobs/{id}/plan`).
//!
//! The plan is [`RenderPlan::of`] the prepared scene, so the scene's mesh
//! assets are fetched from the objects into a folder of their own and the
//! scene prepared as a worker prepares it (meshes parsed, BVHs built).
//! That can take seconds for a big mesh, and a job's stored scene never
//! changes, so each replica keeps the text of the last [`CACHED_PLANS`]
//! jobs' plans in memory and computes each once, however many requests
//! ask at once. (Computing it at submission instead would slow every
//! submission for a view few jobs are asked for, and need a column.)

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use dusk_renderer::scene::{Node, Scene};
use dusk_renderer::{PreparedScene, RenderPlan};
use tokio::sync::OnceCell;

use crate::error::ApiError;
use crate::objects::{Objects, keys};
use crate::store::Store;

/// How many jobs' plans a replica keeps.
pub const CACHED_PLANS: usize = 256;

/// The plans this replica has computed, by job.
#[derive(Debug, Default)]
pub struct PlanCache {
    plans: Mutex<HashMap<i64, Arc<OnceCell<String>>>>,
}

impl PlanCache {
    /// The plan text of `job`, computed once (a failure is not kept: the
    /// next request tries again).
    pub async fn plan(
        &self,
        store: &dyn Store,
        objects: &Objects,
        job: i64,
    ) -> Result<String, ApiError> {
        let cell = {
            let mut plans = self.plans.lock().unwrap_or_else(|p| p.into_inner());
            if plans.len() >= CACHED_PLANS && !plans.contains_key(&job) {
                plans.clear();
            }
            plans.entry(job).or_default().clone()
        };
        cell.get_or_try_init(|| compute(store, objects, job))
            .await
            .cloned()
    }

    /// Forgets a deleted job's plan.
    pub fn forget(&self, job: i64) {
        let mut plans = self.plans.lock().unwrap_or_else(|p| p.into_inner());
        plans.remove(&job);
    }
}

/// The distinct mesh assets (SHA-256 names) a scene's nodes use.
fn meshes(scene: &Scene) -> Vec<String> {
    fn walk(node: &Node, seen: &mut HashSet<String>, out: &mut Vec<String>) {
        if let Some(mesh) = &node.mesh
            && seen.insert(mesh.clone())
        {
            out.push(mesh.clone());
        }
        for child in &node.children {
            walk(child, seen, out);
        }
    }
    let mut out = Vec::new();
    walk(&scene.root, &mut HashSet::new(), &mut out);
    out
}

/// A folder removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A new empty folder for one job's assets.
fn scratch(job: i64) -> Result<Scratch, ApiError> {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("dusk-plan-{}-{job}-{n}", std::process::id()));
    crate::private::create_dir_all(&dir).map_err(|e| ApiError::io("making a plan folder", &e))?;
    Ok(Scratch(dir))
}

async fn compute(store: &dyn Store, objects: &Objects, job: i64) -> Result<String, ApiError> {
    let text = store.scene(job).await?;
    let mut scene = Scene::from_json(&text).map_err(|e| {
        ApiError::Internal(format!("job {job}: its stored scene does not load: {e}"))
    })?;
    let dir = scratch(job)?;
    for sha256 in meshes(&scene) {
        let bytes = objects.get(&keys::asset(&sha256)).await?.ok_or_else(|| {
            ApiError::Conflict(format!(
                "job {job}: mesh asset {sha256} is not in the objects (was it removed?)"
            ))
        })?;
        write(&dir.0, &sha256, &bytes)?;
    }
    scene.asset_dir = Some(dir.0.clone());
    let plan = tokio::task::spawn_blocking(move || {
        let prepared = PreparedScene::new(&scene)?;
        Ok::<_, dusk_renderer::PrepareError>(RenderPlan::of(&prepared).to_string())
    })
    .await
    .map_err(|e| ApiError::internal("preparing the scene", e))?
    .map_err(|e| ApiError::Internal(format!("job {job}: its scene does not prepare: {e}")))?;
    drop(dir);
    Ok(plan)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), ApiError> {
    std::fs::write(dir.join(name), bytes).map_err(|e| ApiError::io("writing a mesh asset", &e))
}
