//! `ylm`, the command-line tool. One subcommand per verb; each parses its arguments,
//! calls the core, and writes its output atomically (a temporary file, then a rename).

mod approx;
mod coefficients;
mod convert;
#[allow(dead_code)] // a general chart module; its whole API is unit-tested
mod chart;
#[allow(dead_code)] // a general expression module; its whole API is unit-tested
mod expr;
mod figures;
mod light;
mod output;
mod preview;
mod prt;
mod render;
mod rotate;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "ylm", version, about = "Spherical harmonics for lighting, rendering and function approximation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render the lecture's figure of the real SH basis: one row per degree l, one sphere per
    /// order m, positive lobes warm and negative lobes cool.
    Basis {
        /// Largest degree shown (rows l = 0..=l_max).
        #[arg(long, default_value_t = 4)]
        l_max: usize,
        /// Output PNG file.
        #[arg(short, long, default_value = "basis.png")]
        output: PathBuf,
        /// Pixel size of each sphere.
        #[arg(long, default_value_t = 120)]
        cell: u32,
        /// Draw |y| as the radius of a polar plot instead of colour on the unit sphere.
        #[arg(long)]
        radius: bool,
        /// Leave out the Condon–Shortley phase (Ramamoorthi–Hanrahan / three.js convention).
        #[arg(long)]
        no_cs_phase: bool,
    },
    /// Approximate a function of x in a basis (best L2 fit through the Gram system), print
    /// the coefficients and the L2 error, and draw G, the approximation, the scaled basis
    /// functions and the error.
    Approx {
        /// The basis.
        #[arg(long, value_enum, default_value_t = approx::BasisKind::Tent)]
        basis: approx::BasisKind,
        /// Number of basis functions.
        #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
        n: i64,
        /// The function of x: + - * / ^, parentheses, pi, e, and sin cos tan exp ln log10
        /// sqrt abs ... (read by a small safe parser, never evaluated as code).
        #[arg(long, default_value = "sin(3*x)*exp(-x)")]
        function: String,
        /// The interval a,b.
        #[arg(long, default_value = "0,2", allow_hyphen_values = true)]
        domain: String,
        /// Order m of the associated Legendre basis.
        #[arg(long, default_value_t = 0)]
        m: i64,
        /// Output figure (.png or .svg).
        #[arg(short, long, default_value = "approx.png")]
        output: PathBuf,
    },
    /// Project an environment map (.hdr, .pfm, .png) onto SH lighting coefficients and write
    /// coefficients.json and coefficients.npy, each texel weighted by its exact solid angle.
    Light {
        /// Input environment map: an image, or a directory of six cube faces
        /// (px/nx/py/ny/pz/nz, posx/negx/..., or right/left/top/bottom/front/back).
        input: PathBuf,
        /// Largest degree.
        #[arg(long, default_value_t = 2)]
        l_max: usize,
        /// Layout; `auto` reads it from the aspect ratio (2:1 lat-long, 1:1 angular map,
        /// 3:4 vertical cross, 4:3 horizontal cross, 6:1 / 1:6 strips); a mirror ball must be named.
        #[arg(long, value_enum, default_value_t = light::LayoutArg::Auto)]
        layout: light::LayoutArg,
        /// Handedness of the map: right (as documented per layout) or left (mirrored on reading).
        #[arg(long, value_enum, default_value_t = light::HandednessArg::Right)]
        handedness: light::HandednessArg,
        /// Frame of the output coefficients: z (ylm's, +z up) or y (engines, +y up).
        #[arg(long, value_enum, default_value_t = light::UpArg::Z)]
        up: light::UpArg,
        /// Convolve with the clamped cosine: irradiance instead of radiance.
        #[arg(long)]
        irradiance: bool,
        /// Window against ringing: none, hanning, lanczos, gaussian:SIGMA, sloan:LAMBDA, or
        /// auto (the smallest Sloan λ that keeps the irradiance >= 0 everywhere).
        #[arg(long, default_value = "none")]
        window: String,
        /// Non-finite pixels: error (default) or treat as zero.
        #[arg(long, value_enum, default_value_t = light::NanArg::Error)]
        nan: light::NanArg,
        /// Set negative pixel values (left by lossy codecs) to zero.
        #[arg(long)]
        clamp_negative: bool,
        /// Coefficients without the Condon–Shortley phase.
        #[arg(long)]
        no_cs_phase: bool,
        /// Skip the preview PNGs and index.html.
        #[arg(long)]
        no_preview: bool,
        /// Engine exports, comma-separated: glsl, hlsl, wgsl, threejs, gltf, unity, filament,
        /// or all (docs/CONVENTIONS.md, "Engine exports").
        #[arg(long)]
        export: Option<String>,
        /// Output directory.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Rotate SH coefficients (a coefficients.json) and record the rotation in its
    /// conventions. Active: the function turns, f'(x) = f(R⁻¹x).
    Rotate {
        /// Input coefficients.json.
        input: PathBuf,
        /// ZYZ Euler angles A,B,C: R = Rz(A)·Ry(B)·Rz(C), degrees unless --radians.
        #[arg(long, allow_hyphen_values = true)]
        euler: Option<String>,
        /// Unit quaternion w,x,y,z (scalar first).
        #[arg(long, allow_hyphen_values = true)]
        quaternion: Option<String>,
        /// 3×3 rotation matrix, nine numbers row by row.
        #[arg(long, allow_hyphen_values = true)]
        matrix: Option<String>,
        /// Read --euler in radians.
        #[arg(long)]
        radians: bool,
        /// Output coefficients.json.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Convert SH coefficients between ylm's coefficients.json and the conventions of peer
    /// libraries (pyshtools, healpy/ducc0, e3nn, sphericart) and engines (three.js, glTF,
    /// Unity, Filament), losslessly; frames and quantities are converted exactly or refused
    /// (docs/CONVENTIONS.md, "Peer conventions").
    Convert {
        /// Input file: coefficients.json, a .npy, sh_threejs.json, EXT_lights_image_based.json,
        /// sh_unity.cs or sh.txt.
        input: PathBuf,
        /// Target format NAME[:OPTION]...: ylm[:cs|nocs][:z-up|y-up][:QUANTITY],
        /// ylm-npy[...same], pyshtools[:4pi|ortho|schmidt|unnorm][:nocs|cs], healpy, ducc0,
        /// e3nn[:integral|component|norm], sphericart, threejs, gltf, unity, filament; bare
        /// arrays also take a QUANTITY (radiance, irradiance, exit_radiance).
        #[arg(long)]
        to: String,
        /// Source format, as --to (default: from the extension and, for JSON, its keys; a
        /// .npy needs it).
        #[arg(long)]
        from: Option<String>,
        /// Drop bands above l = 2 for the l <= 2 engine formats instead of refusing.
        #[arg(long)]
        truncate: bool,
        /// Output file (written atomically).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Bake per-vertex radiance transfer (precomputed radiance transfer, Sloan et al. 2002)
    /// of a mesh (.obj, .ply, .ply.gz, .stl, .gltf, .glb) into transfer.npz, and per texel
    /// of its UV atlas with --texels. Ctrl-C saves a
    /// checkpoint; the same command then resumes.
    Prt {
        /// Input mesh.
        mesh: PathBuf,
        /// Largest degree.
        #[arg(long, default_value_t = 4)]
        l_max: usize,
        /// Transfer: unshadowed (closed form), shadowed (visibility) or interreflected.
        #[arg(long, value_enum, default_value_t = prt::Mode::Shadowed)]
        mode: prt::Mode,
        /// Interreflection bounces (interreflected mode).
        #[arg(long, default_value_t = 1)]
        bounces: usize,
        /// Also bake glossy transfer matrices (V, n, n) of the same mode, for `ylm render
        /// --specular` (Sloan et al. 2002, §6): the light reaching each vertex after
        /// shadowing (and, interreflected, the diffuse light of the surfaces around it).
        #[arg(long)]
        glossy: bool,
        /// Also bake the transfer per texel of a W×H atlas (or N×N for one number) over the
        /// mesh's texture coordinates (OBJ vt, PLY u v, glTF TEXCOORD_0): npz member
        /// `texel_transfer`, which `ylm render` then shades per pixel.
        #[arg(long, value_parser = prt::parse_texels)]
        texels: Option<(usize, usize)>,
        /// Gutter around each UV chart, in texels, baked at the chart's closest point so
        /// bilinear lookups at chart borders stay on the surface.
        #[arg(long, default_value_t = 2)]
        texel_padding: usize,
        /// Rays (Fibonacci sphere directions) per vertex; about half face the surface.
        #[arg(long, default_value_t = 1024)]
        rays: usize,
        /// Diffuse albedo: one value for every vertex (default 1), one per colour channel
        /// (e.g. 0.8,0.5,0.3), or `mesh` for the file's own colours (OBJ material Kd or
        /// vertex colours, PLY red/green/blue, glTF baseColorFactor × COLOR_0; linear RGB).
        /// Several channels bake a coloured transfer (V, n, C) with colour bleeding.
        #[arg(long, value_parser = prt::parse_albedo)]
        albedo: Option<prt::AlbedoArg>,
        /// How the mesh file's colour values are encoded, for --albedo mesh: auto (each
        /// format's usual encoding: OBJ Kd and glTF linear, OBJ vertex colours and PLY
        /// sRGB), srgb (decode every value) or linear (take them as written).
        #[arg(long, default_value = "auto", value_parser = ["auto", "srgb", "linear"])]
        mesh_colours: String,
        /// Ray origin offset along the normal, relative to the bounding-box diagonal.
        #[arg(long, default_value_t = 1e-4)]
        offset: f64,
        /// The mesh's up axis, recorded in the conventions (no axes are converted).
        #[arg(long, value_enum, default_value_t = prt::UpArg::Y)]
        up: prt::UpArg,
        /// Coefficients without the Condon–Shortley phase.
        #[arg(long)]
        no_cs_phase: bool,
        /// Worker threads (0: all cores); the result does not depend on it.
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Discard a checkpoint left by an interrupted bake instead of resuming.
        #[arg(long)]
        restart: bool,
        /// Seconds between checkpoints (negative: only on Ctrl-C).
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
        checkpoint_every: f64,
        /// Memory, in GiB, for the occluded rays' hits kept between passes, so that the
        /// bounces and the glossy pass cast no rays of their own (24 bytes per occluded ray;
        /// vertices that do not fit are cast again; 0: keep none). The result does not
        /// depend on it.
        #[arg(long, default_value = "2", value_parser = prt::parse_gib, allow_negative_numbers = true)]
        hit_cache: usize,
        /// No progress bar.
        #[arg(long)]
        no_progress: bool,
        /// Testing: act as if Ctrl-C arrived after this many vertex passes.
        #[arg(long, hide = true)]
        interrupt_after: Option<usize>,
        /// Output transfer.npz.
        #[arg(short, long, default_value = "transfer.npz")]
        output: PathBuf,
    },
    /// Render a mesh with baked transfer under a light (an environment map or a
    /// coefficients.json): per pixel, radiance = transfer · light. The light is rotated, the
    /// transfer never.
    Render {
        /// Input mesh (the one transfer.npz was baked from).
        mesh: PathBuf,
        /// transfer.npz from `ylm prt`.
        #[arg(long)]
        transfer: PathBuf,
        /// Light: an environment map (.hdr, .pfm, .png; +z up, projected here) or a
        /// coefficients.json (radiance; converted to the mesh's frame and phase).
        #[arg(long)]
        light: PathBuf,
        /// Light rotations about the mesh's up axis, degrees, comma-separated: one image each.
        #[arg(long, allow_hyphen_values = true)]
        rotate: Option<String>,
        /// Camera turntable: this many views evenly around the up axis.
        #[arg(long, default_value_t = 1)]
        turntable: usize,
        /// Camera azimuth about the up axis, degrees (from +x).
        #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
        azimuth: f64,
        /// Camera elevation above the horizon, degrees.
        #[arg(long, default_value_t = 20.0, allow_hyphen_values = true)]
        elevation: f64,
        /// Vertical field of view, degrees.
        #[arg(long, default_value_t = 40.0)]
        fov: f64,
        /// Image size WIDTHxHEIGHT.
        #[arg(long, default_value = "960x540")]
        size: String,
        /// k: k×k samples per pixel.
        #[arg(long, default_value_t = 2)]
        supersample: usize,
        /// PNG exposure (default: automatic from the first frame, then kept).
        #[arg(long)]
        exposure: Option<f64>,
        /// What rays that miss the mesh show.
        #[arg(long, value_enum, default_value_t = BackgroundArg::Light)]
        background: BackgroundArg,
        /// Specular reflectance k_s of a transfer baked with --glossy (default 0.5; 0:
        /// diffuse only): exit radiance = diffuse + k_s × the glossy lobe over the light
        /// reaching the vertex.
        #[arg(long)]
        specular: Option<f64>,
        /// Phong exponent p of the glossy lobe ((p+1)/2π cos^p about the mirror direction);
        /// at low l_max only broad lobes are resolved.
        #[arg(long, default_value_t = 8.0, allow_hyphen_values = true)]
        shininess: f64,
        /// Shade the per-vertex transfer even when the npz has per-texel transfer
        /// (`ylm prt --texels`).
        #[arg(long)]
        per_vertex: bool,
        /// Output image: .png (tone-mapped), .exr, .pfm or .hdr (linear). Sequences get _000, _001, ...
        #[arg(short, long, default_value = "render.png")]
        output: PathBuf,
    },
    /// Run the demo on embedded defaults (no download) and write an HTML report.
    Demo {
        /// Output directory.
        #[arg(short, long, default_value = "ylm-demo")]
        output: PathBuf,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum BackgroundArg {
    /// The light's SH reconstruction.
    Light,
    /// Black.
    Black,
}

fn threads(n: usize) -> ylm_core::Threads {
    if n == 0 {
        ylm_core::Threads::All
    } else {
        ylm_core::Threads::Count(n)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Basis { l_max, output, cell, radius, no_cs_phase } => {
            figures::basis_png(l_max, cell, radius, !no_cs_phase, &output).map(|()| {
                println!("wrote {}", output.display());
            })
        }
        Command::Approx { basis, n, function, domain, m, output } => approx::run(basis, n, &function, &domain, m, &output),
        Command::Light { input, l_max, layout, handedness, up, irradiance, window, nan, clamp_negative, no_cs_phase, no_preview, export, output } => {
            light::parse_exports(export.as_deref()).and_then(|export| {
                light::run(
                    &input,
                    &light::Options { l_max, window, layout, handedness, up, irradiance, nan, clamp_negative, no_cs_phase, preview: !no_preview, export },
                    &output,
                )
            })
        }
        Command::Rotate { input, euler, quaternion, matrix, radians, output } => rotate::run(
            &input,
            rotate::Spec { euler: euler.as_deref(), quaternion: quaternion.as_deref(), matrix: matrix.as_deref(), radians },
            &output,
        ),
        Command::Convert { input, to, from, truncate, output } => convert::run(&input, &to, from.as_deref(), truncate, &output),
        Command::Prt { mesh, l_max, mode, bounces, glossy, texels, texel_padding, rays, albedo, mesh_colours, offset, up, no_cs_phase, threads: th, restart, checkpoint_every, hit_cache, no_progress, interrupt_after, output } => prt::run(
            &mesh,
            &prt::Options {
                l_max,
                mode,
                glossy,
                texels,
                texel_padding,
                mesh_colours: mesh_colours.parse().expect("clap checked the value"),
                bounces,
                rays,
                albedo,
                offset,
                cs_phase: !no_cs_phase,
                up,
                threads: threads(th),
                progress: !no_progress,
                restart,
                checkpoint_every,
                hit_cache_bytes: hit_cache,
                interrupt_after,
            },
            &output,
        ),
        Command::Render { mesh, transfer, light, rotate, turntable, azimuth, elevation, fov, size, supersample, exposure, background, specular, shininess, per_vertex, output } => {
            (|| {
                let opts = render::Options {
                    transfer,
                    light,
                    rotate: rotate.as_deref().map(render::parse_angles).transpose()?.unwrap_or_default(),
                    turntable,
                    azimuth,
                    elevation,
                    fov,
                    size: render::parse_size(&size)?,
                    supersample,
                    exposure,
                    background: match background {
                        BackgroundArg::Light => ylm_render::shading::Background::Light,
                        BackgroundArg::Black => ylm_render::shading::Background::Black,
                    },
                    specular,
                    shininess,
                    per_vertex,
                };
                render::run(&mesh, &opts, &output)
            })()
        }
        Command::Demo { output } => figures::demo(&output),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ylm: error: {e}");
            ExitCode::FAILURE
        }
    }
}
