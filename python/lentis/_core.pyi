"""
lentis ray-tracing kernel
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['BlobMethod', 'COMPILER', 'FUSED', 'FocusSurface', 'ISA', 'LANES', 'LAYOUT', 'PACKETS', 'PRECISION', 'Projection', 'SamplerKind', 'Scene', 'ShadowMode', 'TextureKind', 'VECTOR_EXTENSIONS', 'cpu_features', 'fresnel', 'hardware_threads', 'perlin_noise', 'turbulence', 'zone_table']
class Projection:
    """
    Members:
    
      perspective
    
      orthographic
    """
    __members__: typing.ClassVar[dict[str, Projection]]
    orthographic: typing.ClassVar[Projection]
    perspective: typing.ClassVar[Projection]
    @typing.overload
    def __eq__(self, other: Projection) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: Projection) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class FocusSurface:
    """
    Members:
    
      plane
    
      sphere
    """
    __members__: typing.ClassVar[dict[str, FocusSurface]]
    plane: typing.ClassVar[FocusSurface]
    sphere: typing.ClassVar[FocusSurface]
    @typing.overload
    def __eq__(self, other: FocusSurface) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: FocusSurface) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class BlobMethod:
    """
    Members:
    
      zones
    
      exact
    """
    __members__: typing.ClassVar[dict[str, BlobMethod]]
    exact: typing.ClassVar[BlobMethod]
    zones: typing.ClassVar[BlobMethod]
    @typing.overload
    def __eq__(self, other: BlobMethod) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: BlobMethod) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class SamplerKind:
    """
    Members:
    
      sobol
    
      random
    """
    __members__: typing.ClassVar[dict[str, SamplerKind]]
    random: typing.ClassVar[SamplerKind]
    sobol: typing.ClassVar[SamplerKind]
    @typing.overload
    def __eq__(self, other: SamplerKind) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: SamplerKind) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class ShadowMode:
    """
    Members:
    
      opaque
    
      transmissive
    """
    __members__: typing.ClassVar[dict[str, ShadowMode]]
    opaque: typing.ClassVar[ShadowMode]
    transmissive: typing.ClassVar[ShadowMode]
    @typing.overload
    def __eq__(self, other: ShadowMode) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: ShadowMode) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class TextureKind:
    """
    Members:
    
      none
    
      turbulence
    
      marble
    """
    __members__: typing.ClassVar[dict[str, TextureKind]]
    marble: typing.ClassVar[TextureKind]
    none: typing.ClassVar[TextureKind]
    turbulence: typing.ClassVar[TextureKind]
    @typing.overload
    def __eq__(self, other: TextureKind) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: TextureKind) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class Scene:
    def __init__(self) -> None:
        ...
    def add_blob(self, *, centers: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], strengths: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], radius: typing.SupportsFloat | typing.SupportsIndex, threshold: typing.SupportsFloat | typing.SupportsIndex, zones: typing.SupportsInt | typing.SupportsIndex, method: BlobMethod, tolerance: typing.SupportsFloat | typing.SupportsIndex, material: typing.SupportsInt | typing.SupportsIndex, object_id: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def add_light(self, *, position: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], power: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], inverse_square: bool) -> None:
        ...
    def add_material(self, *, diffuse: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], diffuse2: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], texture: TextureKind, texture_scale: typing.SupportsFloat | typing.SupportsIndex, texture_frame: typing.Annotated[collections.abc.Sequence[typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"]], "FixedSize(3)"], bump: typing.SupportsFloat | typing.SupportsIndex, bump_scale: typing.SupportsFloat | typing.SupportsIndex, specular: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], shininess: typing.SupportsFloat | typing.SupportsIndex, reflection: typing.SupportsFloat | typing.SupportsIndex, transmission: typing.SupportsFloat | typing.SupportsIndex, ior: typing.SupportsFloat | typing.SupportsIndex, absorption: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"]) -> int:
        ...
    def add_plane(self, *, point: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], normal: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], material: typing.SupportsInt | typing.SupportsIndex, object_id: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def add_sphere(self, *, center: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], radius: typing.SupportsFloat | typing.SupportsIndex, material: typing.SupportsInt | typing.SupportsIndex, object_id: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def environment_many(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        Environment radiance along many directions (unit-normalised), (N, 3) float64.
        """
    def far_field(self, *, blob: typing.SupportsInt | typing.SupportsIndex, point: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], rel: typing.SupportsFloat | typing.SupportsIndex, gradient: bool = True) -> dict:
        """
        The TRUE field and its gradient at a point through the source tree (shapes/blob_far.hpp), with bounds of their errors: nodes opened until the gradient (gradient=True) or the field is within rel of its magnitude.
        """
    def field(self, arg0: typing.SupportsInt | typing.SupportsIndex, arg1: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"]) -> float:
        """
        The field (zone approximation or exact, per the blob's method) at a point.
        """
    def intersect(self, arg0: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], arg1: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"]) -> typing.Any:
        """
        Closest hit (t, object_id, point, outward normal) of a ray, or None.
        """
    def intersect_many(self, origins: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], directions: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], report: bool = False) -> tuple:
        """
        Closest-hit distances (inf on a miss) and object ids of many rays (unit-normalised directions); with report=True also the number of rays an exact blob gave up on (returned as misses).
        """
    def render_aov_pass(self, accum: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], aov: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], *, sample_begin: typing.SupportsInt | typing.SupportsIndex, sample_end: typing.SupportsInt | typing.SupportsIndex, seed: typing.SupportsInt | typing.SupportsIndex, threads: typing.SupportsInt | typing.SupportsIndex, jitter: bool, first_normal: bool, progress: typing.Any = None, active: typing.Any = None, accum_even: typing.Any = None) -> dict:
        """
        render_pass that also adds each sample's AOV features (aovs.hpp) into `aov`.
        """
    def render_aovs(self, *, features: bool = False) -> tuple[numpy.typing.NDArray[numpy.float32], numpy.typing.NDArray[numpy.float32], numpy.typing.NDArray[numpy.int32], numpy.typing.NDArray[numpy.float32], numpy.typing.NDArray[numpy.float32]]:
        """
        Centre-ray AOVs (depth, normal, object, albedo, feature normal; the last two empty unless features=True).
        """
    def render_pass(self, accum: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], *, sample_begin: typing.SupportsInt | typing.SupportsIndex, sample_end: typing.SupportsInt | typing.SupportsIndex, seed: typing.SupportsInt | typing.SupportsIndex, threads: typing.SupportsInt | typing.SupportsIndex, progress: typing.Any = None, active: typing.Any = None, accum_even: typing.Any = None) -> dict:
        ...
    def set_camera(self, *, position: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], fwd: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], right: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], up: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], width: typing.SupportsInt | typing.SupportsIndex, height: typing.SupportsInt | typing.SupportsIndex, projection: Projection, tan_half_fov: typing.SupportsFloat | typing.SupportsIndex, ortho_width: typing.SupportsFloat | typing.SupportsIndex, aperture: typing.SupportsFloat | typing.SupportsIndex, aperture_ratio: typing.SupportsFloat | typing.SupportsIndex, focus_distance: typing.SupportsFloat | typing.SupportsIndex, focus_surface: FocusSurface, blades: typing.SupportsInt | typing.SupportsIndex, blade_rotation: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def set_environment_constant(self, *, color: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"]) -> None:
        ...
    def set_environment_image(self, *, image: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], cubemap: bool, scale: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def set_environment_sky(self, *, zenith: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], horizon: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], ground: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], sun_direction: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], sun_color: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], sun_cos: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def set_options(self, *, max_depth: typing.SupportsInt | typing.SupportsIndex, rr_depth: typing.SupportsInt | typing.SupportsIndex, sampler: SamplerKind, shadows: ShadowMode) -> None:
        ...
    def trace_path(self, arg0: typing.SupportsFloat | typing.SupportsIndex, arg1: typing.SupportsFloat | typing.SupportsIndex, arg2: typing.SupportsInt | typing.SupportsIndex, arg3: typing.SupportsInt | typing.SupportsIndex) -> tuple[tuple, list]:
        ...
    @property
    def packets(self) -> bool:
        """
        Trace eligible scenes' camera paths in packets (packet.hpp); the same image either way.
        """
    @packets.setter
    def packets(self, arg1: bool) -> None:
        ...
def _set_cancelled_type(arg0: typing.Any) -> None:
    ...
def cpu_features() -> dict:
    """
    The vector extensions this CPU and its operating system support, as {name: bool}.
    """
def fresnel(cos_i: typing.SupportsFloat | typing.SupportsIndex, n1: typing.SupportsFloat | typing.SupportsIndex, n2: typing.SupportsFloat | typing.SupportsIndex) -> tuple[float, float]:
    """
    Unpolarised Fresnel reflectance and transmitted cosine (0 under total internal reflection).
    """
def hardware_threads() -> int:
    ...
def perlin_noise(points: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
    """
    Perlin's improved noise at each (x, y, z) row, as textures evaluate it.
    """
def turbulence(points: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], freq: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
    """
    The tutorial's turbulence sum (levels 1-9 of |noise(level freq q)| / level) at each texture-space row.
    """
def zone_table(zones: typing.SupportsInt | typing.SupportsIndex) -> tuple[list[float], list[float], list[float]]:
    """
    The zone table for N zones: squared normalised radii of the N-1 zone spheres (N/k) and the slope and intercept of the piecewise-linear approximation of 1/y inside each.
    """
COMPILER: str
FUSED: bool
ISA: str
LANES: int
LAYOUT: int
PACKETS: bool
PRECISION: str
VECTOR_EXTENSIONS: list
