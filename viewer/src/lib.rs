//! # viewer: the frame pipeline in a window (`prt view`)
//!
//! [`run`] opens a winit window with a wgpu surface and shows a scene live: the wgpu
//! backend runs on the window's own device ([`backend_wgpu::WgpuBackend::from_device`]) and
//! the window draws the frame's device buffers with the pipeline's own raster shader, so the
//! frame never comes back to the host; or the CPU backend computes the frame and the window
//! shows its image. The mouse orbits, pans and zooms; keys ([`controls::BINDINGS`]) play,
//! pause, step and scrub the animation, switch method, exp and order, toggle blocker kinds,
//! switch the stage clock, and trace the frame shown against the ray-traced reference; a text
//! overlay shows the plan, frame and stage times, culled pairs and the last reference error.
//!
//! Design decisions:
//! - **The window shows what `prt render` writes.** The window's passes are the host's code
//!   in WGSL (`view.wgsl`): the raster pass is the backend's own pipeline
//!   (`backend_wgpu::raster_pipeline`, 4x MSAA where the scene asks) cleared to transparent
//!   black, then one pass puts the environment through each pixel center behind the part of
//!   the pixel no triangle covered (the resolved alpha) and tone-maps (exposure, Reinhard,
//!   sRGB) into a unorm surface. A still window at the scene's camera
//!   is therefore the headless frame, which the Xvfb test checks within the conformance
//!   suite's pixel tolerance (`--screenshot FILE --frames N`).
//! - **A setting changes the scene, then the pipeline is set up again** (fields and fitted
//!   spheres come from their caches, so a switch costs a set-up, not a bake): the plan
//!   always matches what is shown, with no special runtime paths for the viewer.
//! - **Time advances by whole frames** of the scene (`fps`), so the reference for the frame
//!   shown is the scene's own frame; in a `--frames N` run one frame per drawn frame, so
//!   runs repeat exactly.
//! - The overlay is text drawn on the host (ab_glyph, the font `prt`'s plots embed) into a
//!   small texture, redrawn a few times a second: no UI toolkit (egui-wgpu has no release on
//!   wgpu 30).

mod camera;
pub mod controls;
mod draw;
mod frames;
mod overlay;

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use runtime::timing::{Stage, StageTimes};
use runtime::{FramePose, PairStats, RasterPass};
use scene::{BlockerKind, Scene, VisibilityWindow};
use sh_exp::methods::ExpMethod;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::window::{Window, WindowId};

pub use camera::Orbit;
pub use controls::Action;
pub use frames::{ReferenceError, SourceKind};

use controls::action_for;
use draw::Gpu;
use frames::Source;
use overlay::TextPainter;

/// Why the viewer stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// No window could be opened (no display, or the platform refused).
    #[error("window: {0}")]
    Window(String),
    /// The device or surface failed.
    #[error("device: {0}")]
    Device(String),
    /// The pipeline failed (the scene cannot be run as set).
    #[error(transparent)]
    Runtime(#[from] runtime::RuntimeError),
    /// The screenshot could not be written.
    #[error("screenshot {path}: {reason}")]
    Screenshot {
        /// The file asked for.
        path: String,
        /// What went wrong.
        reason: String,
    },
}

/// How [`run`] runs.
#[derive(Clone, Debug)]
pub struct Options {
    /// The backend computing the frames.
    pub source: SourceKind,
    /// The frame shown first.
    pub frame: usize,
    /// Whether the animation plays from the start.
    pub play: bool,
    /// Close after this many drawn frames (a timed run, or a screenshot).
    pub frames: Option<usize>,
    /// Write the last drawn frame here (PNG) before closing; needs `frames`.
    pub screenshot: Option<PathBuf>,
    /// Show the text overlay.
    pub overlay: bool,
    /// Wait for the display's vertical sync.
    pub vsync: bool,
    /// Rays per vertex of the reference the `R` key traces.
    pub reference_rays: usize,
    /// Keys pressed by the run itself, one before each drawn frame after the first (a
    /// scripted run: `prt view --keys "M ] R"`).
    pub keys: Vec<Action>,
}

/// What a run did, for the caller to print.
#[derive(Clone, Debug)]
pub struct Summary {
    /// Frames drawn.
    pub frames: usize,
    /// Wall seconds from the first drawn frame's start to the last one's end.
    pub seconds: f64,
    /// Wall seconds of the frames after the first (which compiles the kernels).
    pub steady_seconds: f64,
    /// The adapter, its API and the surface format.
    pub adapter: String,
    /// The surface's size.
    pub size: (u32, u32),
    /// Host time per stage, summed over the frames.
    pub stages: StageTimes,
    /// Where the screenshot went.
    pub screenshot: Option<PathBuf>,
    /// The settings at the end (method, exp, order, blocker kinds).
    pub settings: String,
    /// The last frame's culling counts.
    pub pairs: Option<PairStats>,
    /// The last reference error the `R` key traced.
    pub reference: Option<ReferenceError>,
}

/// Opens the window and shows `scene` until it is closed (or `options.frames` are drawn).
pub fn run(scene: Scene, options: Options) -> Result<Summary, ViewerError> {
    if options.screenshot.is_some() && options.frames.is_none() {
        return Err(ViewerError::Window(
            "a screenshot is taken after a set number of frames (--frames N)".into(),
        ));
    }
    let event_loop = EventLoop::new().map_err(|e| {
        ViewerError::Window(format!(
            "cannot open a window ({e}); is there a display (DISPLAY, WAYLAND_DISPLAY)? \
             Without one, run under xvfb-run"
        ))
    })?;
    let mut app = App {
        settings: Settings::of(&scene),
        base: scene,
        options,
        running: None,
        error: None,
        summary: None,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewerError::Window(e.to_string()))?;
    if let Some(e) = app.error {
        return Err(e);
    }
    app.summary
        .ok_or_else(|| ViewerError::Window("the window closed before a frame was drawn".into()))
}

/// Which method blockers use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum MethodMode {
    /// As the scene file says, object by object.
    SceneOwn,
    /// PSF for every rigid blocker.
    Psf,
    /// SHEXP for every blocker.
    Shexp,
}

/// What the keys change.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Settings {
    mode: MethodMode,
    exp: ExpMethod,
    order: usize,
    spheres: bool,
    fields: bool,
    sync_stages: bool,
    visibility_window: Option<VisibilityWindow>,
    sun_shadows: scene::SunShadows,
}

impl Settings {
    fn of(scene: &Scene) -> Self {
        Self {
            mode: MethodMode::SceneOwn,
            exp: scene.method,
            order: scene.order,
            spheres: true,
            fields: true,
            sync_stages: false,
            visibility_window: scene.visibility_window(),
            sun_shadows: scene.shading.sun_shadows,
        }
    }

    /// `base` as these settings change it.
    fn scene(&self, base: &Scene) -> Scene {
        let mut scene = base.clone();
        scene.order = self.order;
        scene.method = self.exp;
        scene.shading.visibility_window = scene::WindowChoice::Fixed(self.visibility_window);
        scene.shading.sun_shadows = self.sun_shadows;
        match self.mode {
            MethodMode::SceneOwn => {}
            MethodMode::Psf => scene.use_psf(),
            MethodMode::Shexp => scene.use_spheres(),
        }
        for object in &mut scene.objects {
            let off = match object.kind {
                BlockerKind::Spheres => !self.spheres,
                BlockerKind::Field => !self.fields,
                BlockerKind::None => false,
            };
            if off {
                object.kind = BlockerKind::None;
            }
        }
        scene
    }

    fn describe(&self) -> String {
        let mode = match self.mode {
            MethodMode::SceneOwn => "the scene's own",
            MethodMode::Psf => "PSF (rigid), SHEXP (deforming)",
            MethodMode::Shexp => "SHEXP for all",
        };
        let on = |b: bool| if b { "on" } else { "off" };
        let window = match &self.visibility_window {
            None => "none".to_string(),
            Some(w) => format!("{} +{}", w.window.name(), w.margin),
        };
        format!(
            "blockers: {mode}; exp {}; order {}; spheres {}, fields {}; vis window {window}; \
             sun shadows {}",
            self.exp.name(),
            self.order,
            on(self.spheres),
            on(self.fields),
            self.sun_shadows.name()
        )
    }
}

/// The next exp method in the cycle (accurate only where the backend has it).
fn next_exp(exp: ExpMethod, kind: SourceKind) -> ExpMethod {
    let cycle = [
        ExpMethod::HYB,
        ExpMethod::PS,
        ExpMethod::Ol,
        ExpMethod::Accurate,
    ];
    let at = cycle
        .iter()
        .position(|e| e.name() == exp.name())
        .unwrap_or(0);
    let next = cycle[(at + 1) % cycle.len()];
    if next == ExpMethod::Accurate && kind != SourceKind::Cpu {
        cycle[0]
    } else {
        next
    }
}

struct App {
    base: Scene,
    settings: Settings,
    options: Options,
    running: Option<Running>,
    error: Option<ViewerError>,
    summary: Option<Summary>,
}

/// Mouse buttons held and where the cursor was.
#[derive(Default)]
struct Mouse {
    orbiting: bool,
    panning: bool,
    last: Option<(f64, f64)>,
}

struct Running {
    window: Arc<Window>,
    gpu: Gpu,
    scene: Scene,
    source: Source,
    orbit: Orbit,
    frame: usize,
    playing: bool,
    /// Scene time not yet turned into whole frames.
    pending_seconds: f64,
    last_tick: Instant,
    drawn: usize,
    first_start: Option<Instant>,
    steady_start: Option<Instant>,
    stages: StageTimes,
    recent: VecDeque<(f64, StageTimes)>,
    pairs: Option<PairStats>,
    pairs_at: Option<Instant>,
    reference: Option<ReferenceError>,
    message: String,
    overlay: bool,
    help: bool,
    overlay_at: Option<Instant>,
    painter: TextPainter,
    mouse: Mouse,
}

/// Frames the overlay's running means cover.
const RECENT_FRAMES: usize = 30;
/// How often the overlay (and the culling counters it shows) are refreshed.
const OVERLAY_PERIOD: Duration = Duration::from_millis(400);

impl App {
    fn fail(&mut self, event_loop: &ActiveEventLoop, error: ViewerError) {
        self.error = Some(error);
        event_loop.exit();
    }

    fn start(&self, event_loop: &ActiveEventLoop) -> Result<Running, ViewerError> {
        let camera = &self.base.camera;
        let attributes = Window::default_attributes()
            .with_title(format!("prt view: {}", self.base.source))
            .with_inner_size(winit::dpi::PhysicalSize::new(
                camera.width as u32,
                camera.height as u32,
            ));
        let window = Arc::new(
            event_loop
                .create_window(attributes)
                .map_err(|e| ViewerError::Window(e.to_string()))?,
        );
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: backend_wgpu::WgpuBackend::instance_backends(),
            ..wgpu::InstanceDescriptor::new_with_display_handle(Box::new(
                event_loop.owned_display_handle(),
            ))
        });
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| ViewerError::Device(format!("no surface for the window: {e}")))?;
        let size = window.inner_size();
        let gpu = Gpu::new(
            &instance,
            surface,
            (size.width, size.height),
            self.options.vsync,
            &self.base.light.image,
            self.base.camera.samples,
        )?;
        if self.options.screenshot.is_some() && !gpu.can_screenshot() {
            return Err(ViewerError::Device(
                "the surface cannot be copied from (no COPY_SRC usage): no screenshot".into(),
            ));
        }
        let scene = self.settings.scene(&self.base);
        let source = Source::new(self.options.source, &gpu, &scene, self.settings.sync_stages)?;
        let frames = self.base.frames.max(1);
        Ok(Running {
            orbit: Orbit::new(camera),
            frame: self.options.frame % frames,
            playing: self.options.play,
            pending_seconds: 0.0,
            last_tick: Instant::now(),
            drawn: 0,
            first_start: None,
            steady_start: None,
            stages: StageTimes::default(),
            recent: VecDeque::new(),
            pairs: None,
            pairs_at: None,
            reference: None,
            message: String::new(),
            overlay: self.options.overlay,
            help: false,
            overlay_at: None,
            painter: TextPainter::new(),
            mouse: Mouse::default(),
            window,
            gpu,
            scene,
            source,
        })
    }

    /// Applies a key's action; a setting's change sets the pipeline up again.
    fn act(&mut self, action: Action, event_loop: &ActiveEventLoop) -> Result<(), ViewerError> {
        let frames = self.base.frames.max(1);
        let kind = self.options.source;
        let Some(r) = self.running.as_mut() else {
            return Ok(());
        };
        let step = |r: &mut Running, by: isize| {
            r.playing = false;
            r.frame = (r.frame as isize + by).rem_euclid(frames as isize) as usize;
        };
        let mut settings = self.settings;
        match action {
            Action::PlayPause => {
                r.playing = !r.playing;
                r.pending_seconds = 0.0;
                r.last_tick = Instant::now();
            }
            Action::StepBack => step(r, -1),
            Action::StepOn => step(r, 1),
            Action::ScrubBack => step(r, -10),
            Action::ScrubOn => step(r, 10),
            Action::NextMethod => {
                settings.mode = match settings.mode {
                    MethodMode::SceneOwn => MethodMode::Psf,
                    MethodMode::Psf => MethodMode::Shexp,
                    MethodMode::Shexp => MethodMode::SceneOwn,
                }
            }
            Action::NextExp => settings.exp = next_exp(settings.exp, kind),
            Action::OrderDown => settings.order = (settings.order - 1).max(2),
            Action::OrderUp => settings.order = (settings.order + 1).min(max_gpu_order()),
            Action::ToggleSpheres => settings.spheres = !settings.spheres,
            Action::ToggleFields => settings.fields = !settings.fields,
            Action::ToggleVisibilityWindow => {
                settings.visibility_window = match settings.visibility_window {
                    Some(_) => None,
                    None => Some(
                        self.base
                            .visibility_window()
                            .unwrap_or(scene::AUTO_VISIBILITY_WINDOW),
                    ),
                }
            }
            Action::ToggleSunShadows => {
                settings.sun_shadows = match settings.sun_shadows {
                    scene::SunShadows::Spheres => scene::SunShadows::Sh,
                    scene::SunShadows::Sh => scene::SunShadows::Spheres,
                }
            }
            Action::ToggleSyncStages => settings.sync_stages = !settings.sync_stages,
            Action::Reference => {
                r.message = format!(
                    "tracing frame {} ({} rays per vertex)...",
                    r.frame, self.options.reference_rays
                );
                let error =
                    r.source
                        .reference_error(&r.scene, r.frame, self.options.reference_rays)?;
                r.message = String::new();
                r.reference = Some(error);
                r.overlay_at = None;
            }
            Action::ResetCamera => r.orbit.reset(),
            Action::ToggleOverlay => {
                r.overlay = !r.overlay;
                r.overlay_at = None;
                if !r.overlay {
                    r.gpu.set_panel(None);
                }
            }
            Action::ToggleHelp => {
                r.help = !r.help;
                r.overlay_at = None;
            }
            Action::Quit => event_loop.exit(),
        }
        if settings != self.settings {
            let start = Instant::now();
            let scene = settings.scene(&self.base);
            r.source = Source::new(kind, &r.gpu, &scene, settings.sync_stages)?;
            r.scene = scene;
            r.recent.clear();
            r.reference = None;
            r.pairs_at = None;
            r.overlay_at = None;
            r.message = format!("set up again in {:.2} s", start.elapsed().as_secs_f64());
            self.settings = settings;
        }
        Ok(())
    }

    /// Draws one frame (after the scripted key for it); false when the run is over.
    fn redraw(&mut self, event_loop: &ActiveEventLoop) -> Result<bool, ViewerError> {
        let drawn = self.running.as_ref().map_or(0, |r| r.drawn);
        if drawn > 0 {
            if let Some(&action) = self.options.keys.get(drawn - 1) {
                self.act(action, event_loop)?;
            }
        }
        let frames = self.base.frames.max(1);
        let limit = self.options.frames;
        let fps = self.base.fps;
        let exposure = self.base.exposure as f32;
        let settings = self.settings;
        let Some(r) = self.running.as_mut() else {
            return Ok(true);
        };
        let now = Instant::now();
        if r.playing {
            if limit.is_some() {
                // A set run advances one scene frame per drawn frame.
                if r.drawn > 0 {
                    r.frame = (r.frame + 1) % frames;
                }
            } else {
                r.pending_seconds += (now - r.last_tick).as_secs_f64();
                let whole = (r.pending_seconds * fps).floor();
                r.pending_seconds -= whole / fps;
                r.frame = (r.frame + whole as usize) % frames;
            }
        }
        r.last_tick = now;
        let (width, height) = r.gpu.size();
        let camera = r.orbit.camera(width as usize, height as usize);
        let view_projection = camera.view_projection();
        let pass = RasterPass {
            width,
            height,
            view_projection: view_projection.to_cols_array().map(|x| x as f32),
            clear: [0.0; 3],
            samples: camera.samples,
        };
        let last = limit.is_some_and(|n| r.drawn + 1 >= n);
        let screenshot = if last {
            self.options.screenshot.as_deref()
        } else {
            None
        };
        // The overlay shows this frame's number and settings, and the frames before it's
        // times and counters (the culling counters are a readback: read with the overlay).
        if r.overlay && r.overlay_at.is_none_or(|t| t.elapsed() >= OVERLAY_PERIOD) {
            if r.drawn > 0 && r.pairs_at.is_none_or(|t| t.elapsed() >= OVERLAY_PERIOD) {
                r.pairs = Some(r.source.pairs()?);
                r.pairs_at = Some(Instant::now());
            }
            let lines = overlay_lines(r, &settings, frames);
            let panel = r.painter.panel(&lines, width.saturating_sub(16));
            r.gpu.set_panel(Some(&panel));
            r.overlay_at = Some(Instant::now());
        }
        let pose = FramePose::of_scene(&r.scene, r.scene.time(r.frame));
        let start = Instant::now();
        r.first_start.get_or_insert(start);
        if r.drawn == 1 {
            r.steady_start = Some(start);
        }
        let gpu = &mut r.gpu;
        let (times, shown) = r.source.frame(&r.scene, &pose, &pass, |image| {
            gpu.draw(image, view_projection, exposure, screenshot)
        })?;
        if !shown? {
            return Ok(true);
        }
        let seconds = start.elapsed().as_secs_f64();
        r.drawn += 1;
        r.stages.accumulate(&times);
        r.recent.push_back((seconds, times));
        if r.recent.len() > RECENT_FRAMES {
            r.recent.pop_front();
        }
        if last {
            let end = Instant::now();
            r.pairs = Some(r.source.pairs()?);
            self.summary = Some(summary(
                r,
                end,
                self.options.screenshot.clone(),
                settings.describe(),
            ));
            return Ok(false);
        }
        Ok(true)
    }
}

fn max_gpu_order() -> usize {
    *backend_wgpu::ORDERS.end() as usize
}

fn summary(r: &Running, end: Instant, screenshot: Option<PathBuf>, settings: String) -> Summary {
    let since = |t: Option<Instant>| t.map_or(0.0, |t| (end - t).as_secs_f64());
    Summary {
        frames: r.drawn,
        seconds: since(r.first_start),
        steady_seconds: since(r.steady_start),
        adapter: format!("{}, surface {:?}", r.source.adapter(), r.gpu.format()),
        size: r.gpu.size(),
        stages: r.stages.clone(),
        screenshot,
        settings,
        pairs: r.pairs,
        reference: r.reference,
    }
}

fn overlay_lines(r: &Running, settings: &Settings, frames: usize) -> Vec<String> {
    let (width, height) = r.gpu.size();
    let mut lines = vec![
        format!(
            "{} on {}, {width}x{height}; frame {}/{} ({:.2} s), {}",
            r.scene.source,
            r.source.adapter(),
            r.frame,
            frames,
            r.scene.time(r.frame),
            if r.playing { "playing" } else { "paused" }
        ),
        settings.describe(),
    ];
    let plan = r.source.plan();
    let mut stages = Vec::new();
    for (on, name) in [
        (plan.spheres, "spheres"),
        (plan.sun, "sun"),
        (plan.fields, "fields"),
        (plan.sources, "sources"),
        (plan.transfer, "transfer"),
    ] {
        if on {
            stages.push(name);
        }
    }
    lines.push(format!(
        "plan: {}; self-shadowed: {}",
        if stages.is_empty() {
            "shading only".to_string()
        } else {
            stages.join(", ")
        },
        if plan.self_shadowed.is_empty() {
            "none".to_string()
        } else {
            plan.self_shadowed.join(", ")
        }
    ));
    if !r.recent.is_empty() {
        let n = r.recent.len() as f64;
        let mean = r.recent.iter().map(|(s, _)| s).sum::<f64>() / n;
        let mut stages = StageTimes::default();
        for (_, t) in &r.recent {
            stages.accumulate(t);
        }
        let stages = stages.scaled(1.0 / n);
        lines.push(format!(
            "{:.1} ms per frame ({:.1} fps), last {} frames",
            mean * 1e3,
            1.0 / mean.max(1e-9),
            r.recent.len()
        ));
        let clock = if settings.sync_stages || matches!(r.source, Source::Cpu(..)) {
            "each stage's work"
        } else {
            "recording; S: each stage's work"
        };
        let per_stage: Vec<String> = Stage::ALL
            .iter()
            .filter(|s| stages[**s] > 0.0)
            .map(|s| format!("{} {:.1}", s.name(), stages[*s] * 1e3))
            .collect();
        lines.push(format!("stage ms ({clock}):"));
        for chunk in per_stage.chunks(5) {
            lines.push(format!("  {}", chunk.join("  ")));
        }
    }
    if let Some(p) = r.pairs {
        lines.push(format!(
            "pairs: {} accumulated, {} culled; fields {} multiplied, {} culled; clamped {}",
            p.accumulated, p.culled, p.fields_multiplied, p.fields_culled, p.clamped
        ));
    }
    if let Some(e) = &r.reference {
        lines.push(format!(
            "frame {} vs reference ({} rays, {:.1} s): RMSE {:.3e} full light, {:.3e} projected",
            e.frame, e.rays, e.seconds, e.full.rmse, e.projected.rmse
        ));
    }
    if !r.message.is_empty() {
        lines.push(r.message.clone());
    }
    if r.help {
        lines.extend(controls::help_lines(6));
    } else {
        lines.push("F1: keys".into());
    }
    lines
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.running.is_some() {
            return;
        }
        match self.start(event_loop) {
            Ok(running) => {
                running.window.request_redraw();
                self.running = Some(running);
            }
            Err(e) => self.fail(event_loop, e),
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        let result = match event {
            WindowEvent::CloseRequested => {
                event_loop.exit();
                Ok(())
            }
            WindowEvent::Resized(size) => {
                if let Some(r) = self.running.as_mut() {
                    r.gpu.resize(size.width, size.height);
                    r.overlay_at = None;
                }
                Ok(())
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                match action_for(&event.logical_key) {
                    Some(action) => self.act(action, event_loop),
                    None => Ok(()),
                }
            }
            WindowEvent::MouseInput { state, button, .. } => {
                if let Some(r) = self.running.as_mut() {
                    let down = state == ElementState::Pressed;
                    match button {
                        MouseButton::Left => r.mouse.orbiting = down,
                        MouseButton::Right | MouseButton::Middle => r.mouse.panning = down,
                        _ => {}
                    }
                }
                Ok(())
            }
            WindowEvent::CursorMoved { position, .. } => {
                if let Some(r) = self.running.as_mut() {
                    if let Some((x, y)) = r.mouse.last {
                        let (dx, dy) = (position.x - x, position.y - y);
                        if r.mouse.orbiting {
                            r.orbit.orbit(dx, dy);
                        } else if r.mouse.panning {
                            r.orbit.pan(dx, dy);
                        }
                    }
                    r.mouse.last = Some((position.x, position.y));
                }
                Ok(())
            }
            WindowEvent::MouseWheel { delta, .. } => {
                if let Some(r) = self.running.as_mut() {
                    let lines = match delta {
                        MouseScrollDelta::LineDelta(_, y) => f64::from(y),
                        MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                    };
                    r.orbit.zoom(lines);
                }
                Ok(())
            }
            WindowEvent::RedrawRequested => match self.redraw(event_loop) {
                Ok(true) => {
                    if let Some(r) = &self.running {
                        r.window.request_redraw();
                    }
                    Ok(())
                }
                Ok(false) => {
                    event_loop.exit();
                    Ok(())
                }
                Err(e) => Err(e),
            },
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.fail(event_loop, e);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_change_the_scene_as_described() {
        let base = scene::default_scene();
        let mut settings = Settings::of(&base);
        let same = settings.scene(&base);
        assert_eq!(same.order, base.order);
        let kinds = |s: &Scene| s.objects.iter().map(|o| o.kind).collect::<Vec<_>>();
        assert_eq!(kinds(&same), kinds(&base));
        settings.mode = MethodMode::Shexp;
        assert!(settings
            .scene(&base)
            .objects
            .iter()
            .all(|o| o.kind != BlockerKind::Field));
        settings.mode = MethodMode::SceneOwn;
        settings.spheres = false;
        let no_spheres = settings.scene(&base);
        assert!(no_spheres
            .objects
            .iter()
            .all(|o| o.kind != BlockerKind::Spheres));
        assert!(no_spheres
            .objects
            .iter()
            .any(|o| o.kind == BlockerKind::Field));
        settings.order = 6;
        assert_eq!(settings.scene(&base).order, 6);
    }

    #[test]
    fn the_exp_cycle_skips_accurate_off_the_cpu() {
        let mut exp = ExpMethod::HYB;
        let mut seen = Vec::new();
        for _ in 0..4 {
            exp = next_exp(exp, SourceKind::Wgpu);
            seen.push(exp.name());
        }
        assert_eq!(seen, ["ps", "ol", "hyb", "ps"]);
        assert_eq!(
            next_exp(ExpMethod::Ol, SourceKind::Cpu),
            ExpMethod::Accurate
        );
    }
}
