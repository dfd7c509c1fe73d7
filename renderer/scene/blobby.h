// Blobby implicit surfaces (RISpec 3.2 RiBlobby; PRMan application note 31): a
// program of primitive fields (ellipsoids, segments, constants) combined by
// operators (add, multiply, max, min, subtract, divide, negate, identity), whose
// last value's level set at 0.421875 is the surface. It is meshed by marching
// tetrahedra over a grid fine enough for its size on screen, with normals from
// the field's gradient and vertex primitive variables blended by each leaf's
// share of the field.
#pragma once
#include <string>
#include <vector>

#include "rib/params.h"
#include "scene/scene_desc.h"

namespace inkray::scene {

// The field value the surface is drawn at: a lone ellipsoid blob's surface lies at
// half its matrix's unit radius ((1 - 0.25)^3; the value Aqsis and PRMan use).
constexpr float kBlobbyThreshold = 0.421875f;

struct BlobbyProgram {
    enum class Kind { Constant, Ellipsoid, Segment, Plane, Add, Multiply, Max, Min, Subtract, Divide, Negate, Identity };
    struct Instr {
        Kind kind;
        int leaf = -1;              // leaves: their index among the leaves (primvars)
        std::vector<int> operands;  // operators: the instructions they combine
        float constant = 0;         // Constant
        M44f toUnit;                // Ellipsoid, Segment: object space to the blob's unit space (row vectors)
        V3f a, b;                   // Segment: end points (in its matrix's space)
        float radius = 1;           // Segment
        V3f lo, hi;                 // leaves: where the field is not zero (object space)
    };
    std::vector<Instr> code;
    int leaves = 0;

    // Checks and decodes a Blobby request's arrays (errors at `loc`).
    static BlobbyProgram decode(const SourceLoc& loc, int nleaf, const std::vector<int>& code,
                                const std::vector<float>& floats, const std::vector<std::string>& strings,
                                std::vector<std::string>& warnings);
    // The box where ellipsoids and segments have a field; false if there are none.
    bool bound(V3f& lo, V3f& hi) const;
    // The field at a point (every leaf evaluated: for tests and small programs).
    float field(const V3f& p) const;
};

// The mesh of a Blobby: `cells` grid cells along the longest side of its bound,
// primitive variables from `params` ("vertex"/"varying" ones hold a value per leaf).
Mesh polygonizeBlobby(const SourceLoc& loc, const BlobbyProgram& program, int cells, const rib::ParamList& params);

}  // namespace inkray::scene
