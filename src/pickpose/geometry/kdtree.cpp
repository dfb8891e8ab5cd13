#include "pickpose/geometry/kdtree.h"

#include <algorithm>
#include <cmath>
#include <nanoflann.hpp>

namespace pickpose {

namespace {

// nanoflann adaptor over the caller's vector: index i of the tree is point finite[i].
struct FiniteAdaptor {
  const std::vector<Vec3f>* points = nullptr;
  std::vector<int> finite;
  std::size_t kdtree_get_point_count() const { return finite.size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const {
    return (*points)[static_cast<std::size_t>(finite[i])][static_cast<int>(dim)];
  }
  template <class Box> bool kdtree_get_bbox(Box&) const { return false; }
};

using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, FiniteAdaptor>,
                                                  FiniteAdaptor, 3, std::uint32_t>;

}  // namespace

struct KdTree::Impl {
  FiniteAdaptor adaptor;
  std::unique_ptr<Index> index;
};

KdTree::KdTree(const std::vector<Vec3f>& points, int leaf_size) : impl_(std::make_unique<Impl>()) {
  impl_->adaptor.points = &points;
  impl_->adaptor.finite.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (points[i].allFinite()) impl_->adaptor.finite.push_back(static_cast<int>(i));
  }
  impl_->index = std::make_unique<Index>(
      3, impl_->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(std::max(1, leaf_size)));
}

KdTree::~KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;

std::size_t KdTree::size() const { return impl_->adaptor.finite.size(); }

int KdTree::Nearest(const Vec3f& query, float* squared_distance) const {
  if (size() == 0 || !query.allFinite()) {
    if (squared_distance) *squared_distance = std::numeric_limits<float>::infinity();
    return -1;
  }
  std::uint32_t index = 0;
  float d2 = 0;
  nanoflann::KNNResultSet<float, std::uint32_t> result(1);
  result.init(&index, &d2);
  impl_->index->findNeighbors(result, query.data(), nanoflann::SearchParams());
  if (squared_distance) *squared_distance = d2;
  return impl_->adaptor.finite[index];
}

void KdTree::Knn(const Vec3f& query, int k, std::vector<int>& indices,
                 std::vector<float>& squared_distances) const {
  indices.clear();
  squared_distances.clear();
  if (k <= 0 || size() == 0 || !query.allFinite()) return;
  const std::size_t want = std::min<std::size_t>(static_cast<std::size_t>(k), size());
  std::vector<std::uint32_t> found(want);
  squared_distances.resize(want);
  nanoflann::KNNResultSet<float, std::uint32_t> result(want);
  result.init(found.data(), squared_distances.data());
  impl_->index->findNeighbors(result, query.data(), nanoflann::SearchParams());
  const std::size_t n = result.size();
  squared_distances.resize(n);
  indices.resize(n);
  for (std::size_t i = 0; i < n; ++i) indices[i] = impl_->adaptor.finite[found[i]];
}

void KdTree::Radius(const Vec3f& query, float radius, std::vector<int>& indices,
                    std::vector<float>& squared_distances) const {
  indices.clear();
  squared_distances.clear();
  if (!(radius > 0) || size() == 0 || !query.allFinite()) return;
  std::vector<std::pair<std::uint32_t, float>> found;
  // nanoflann 1.4: the radius is squared.
  impl_->index->radiusSearch(query.data(), radius * radius, found, nanoflann::SearchParams(32, 0, false));
  // Sorted by distance, ties by index, so results do not depend on the tree layout.
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
    return a.second < b.second || (a.second == b.second && a.first < b.first);
  });
  indices.resize(found.size());
  squared_distances.resize(found.size());
  for (std::size_t i = 0; i < found.size(); ++i) {
    indices[i] = impl_->adaptor.finite[found[i].first];
    squared_distances[i] = found[i].second;
  }
}

void KdTree::RadiusUnsorted(const Vec3f& query, float radius, std::vector<int>& indices) const {
  indices.clear();
  if (!(radius > 0) || size() == 0 || !query.allFinite()) return;
  // A result set that stores original indices directly (no pairs, no sort).
  struct Collect {
    const std::vector<int>& finite;
    std::vector<int>& out;
    float radius2;
    std::size_t size() const { return out.size(); }
    bool full() const { return true; }
    bool addPoint(float d2, std::uint32_t i) {
      if (d2 < radius2) out.push_back(finite[i]);
      return true;
    }
    float worstDist() const { return radius2; }
  } collect{impl_->adaptor.finite, indices, radius * radius};
  impl_->index->findNeighbors(collect, query.data(), nanoflann::SearchParams(32, 0, false));
}

}  // namespace pickpose
