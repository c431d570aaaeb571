#include "common/hdf5_file.h"

#include <hdf5.h>

#include <algorithm>

#include "common/errors.h"

namespace shearband
{

  namespace
  {

    struct Handle
    { // closes an HDF5 id with the right function
      hid_t id;
      herr_t (*close)(hid_t);
      ~Handle()
      {
        if (id >= 0)
          close(id);
      }
    };

    [[noreturn]] void
    fail(const std::string &file, const std::string &what)
    {
      throw RunError("HDF5 file " + file + ": " + what);
    }

    template <class T>
    void
    write_dataset(hid_t                      file,
                  const std::string         &name,
                  const std::string         &path,
                  const T                   *data,
                  std::size_t                n,
                  std::vector<std::uint64_t> dims,
                  hid_t                      type)
    {
      if (dims.empty())
        dims = {n};
      std::uint64_t total = 1;
      for (auto d : dims)
        total *= d;
      if (total != n)
        fail(name, "dataset " + path + ": shape does not match the data");
      std::vector<hsize_t> hd(dims.begin(), dims.end());
      Handle space{H5Screate_simple(int(hd.size()), hd.data(), nullptr),
                   H5Sclose};
      Handle lcpl{H5Pcreate(H5P_LINK_CREATE), H5Pclose};
      H5Pset_create_intermediate_group(lcpl.id, 1);
      // Every dataset with data carries a Fletcher-32 checksum (HDF5 verifies
      // it on read), which needs chunks: whole rows, up to about 4 MB a chunk.
      Handle dcpl{H5Pcreate(H5P_DATASET_CREATE), H5Pclose};
      if (n > 0)
        {
          std::vector<hsize_t> chunk = hd;
          const std::size_t    row = H5Tget_size(type) * std::size_t(n / hd[0]);
          chunk[0] =
            std::max<hsize_t>(1,
                              std::min<hsize_t>(hd[0],
                                                (std::size_t(4) << 20) /
                                                  std::max<std::size_t>(row,
                                                                        1)));
          if (H5Pset_chunk(dcpl.id, int(chunk.size()), chunk.data()) < 0 ||
              H5Pset_fletcher32(dcpl.id) < 0)
            fail(name, "cannot set the checksum of dataset " + path);
        }
      Handle set{
        H5Dcreate2(
          file, path.c_str(), type, space.id, lcpl.id, dcpl.id, H5P_DEFAULT),
        H5Dclose};
      if (set.id < 0)
        fail(name, "cannot create dataset " + path);
      if (n > 0 &&
          H5Dwrite(set.id, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
        fail(name, "cannot write dataset " + path);
    }

    template <class T>
    std::vector<T>
    read_dataset(hid_t              file,
                 const std::string &name,
                 const std::string &path,
                 hid_t              type)
    {
      if (H5Lexists(file, path.c_str(), H5P_DEFAULT) <= 0)
        throw InputError(name, "", "missing dataset " + path);
      Handle set{H5Dopen2(file, path.c_str(), H5P_DEFAULT), H5Dclose};
      if (set.id < 0)
        throw InputError(name, "", "cannot open dataset " + path);
      Handle         space{H5Dget_space(set.id), H5Sclose};
      const hssize_t n = H5Sget_simple_extent_npoints(space.id);
      std::vector<T> out(std::size_t(n > 0 ? n : 0));
      if (n > 0 &&
          H5Dread(set.id, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
        throw InputError(name,
                         "",
                         "cannot read dataset " + path +
                           " (its checksum fails, or the file is damaged)");
      return out;
    }

    void
    write_attr(hid_t              file,
               const std::string &name,
               const std::string &attr,
               hid_t              type,
               const void        *v)
    {
      if (H5Aexists(file, attr.c_str()) > 0)
        H5Adelete(file, attr.c_str());
      Handle space{H5Screate(H5S_SCALAR), H5Sclose};
      Handle a{H5Acreate2(
                 file, attr.c_str(), type, space.id, H5P_DEFAULT, H5P_DEFAULT),
               H5Aclose};
      if (a.id < 0 || H5Awrite(a.id, type, v) < 0)
        fail(name, "cannot write attribute " + attr);
    }

    template <class T>
    T
    read_attr(hid_t              file,
              const std::string &name,
              const std::string &attr,
              hid_t              type)
    {
      if (H5Aexists(file, attr.c_str()) <= 0)
        throw InputError(name, "", "missing attribute " + attr);
      Handle a{H5Aopen(file, attr.c_str(), H5P_DEFAULT), H5Aclose};
      T      v{};
      if (a.id < 0 || H5Aread(a.id, type, &v) < 0)
        throw InputError(name, "", "cannot read attribute " + attr);
      return v;
    }

  } // namespace

  Hdf5File::Hdf5File(const std::string &path, Mode mode)
    : path_(path)
  {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); // we report errors ourselves
    if (mode == Mode::read)
      {
        file_ = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
        if (file_ < 0)
          throw InputError(path, "", "cannot open as an HDF5 file");
      }
    else
      {
        // The HDF5 1.10 format: its object headers (and so the attributes)
        // carry checksums too.
        Handle fapl{H5Pcreate(H5P_FILE_ACCESS), H5Pclose};
        H5Pset_libver_bounds(fapl.id, H5F_LIBVER_V110, H5F_LIBVER_LATEST);
        file_ = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.id);
        if (file_ < 0)
          fail(path, "cannot create");
      }
  }

  Hdf5File::~Hdf5File()
  {
    if (file_ >= 0)
      H5Fclose(file_);
  }

  void
  Hdf5File::create_group(const std::string &path)
  {
    Handle lcpl{H5Pcreate(H5P_LINK_CREATE), H5Pclose};
    H5Pset_create_intermediate_group(lcpl.id, 1);
    Handle g{H5Gcreate2(file_, path.c_str(), lcpl.id, H5P_DEFAULT, H5P_DEFAULT),
             H5Gclose};
    if (g.id < 0)
      fail(path_, "cannot create group " + path);
  }

  void
  Hdf5File::write(const std::string         &p,
                  const std::vector<double> &d,
                  std::vector<std::uint64_t> dims)
  {
    write_dataset(
      file_, path_, p, d.data(), d.size(), std::move(dims), H5T_NATIVE_DOUBLE);
  }
  void
  Hdf5File::write(const std::string               &p,
                  const std::vector<std::int64_t> &d,
                  std::vector<std::uint64_t>       dims)
  {
    write_dataset(
      file_, path_, p, d.data(), d.size(), std::move(dims), H5T_NATIVE_INT64);
  }
  void
  Hdf5File::write(const std::string &p, const std::vector<std::uint8_t> &d)
  {
    write_dataset(file_, path_, p, d.data(), d.size(), {}, H5T_NATIVE_UINT8);
  }
  void
  Hdf5File::write(const std::string &p, const std::vector<std::uint32_t> &d)
  {
    write_dataset(file_, path_, p, d.data(), d.size(), {}, H5T_NATIVE_UINT32);
  }
  void
  Hdf5File::write_attribute(const std::string &name, double v)
  {
    write_attr(file_, path_, name, H5T_NATIVE_DOUBLE, &v);
  }
  void
  Hdf5File::write_attribute(const std::string &name, std::int64_t v)
  {
    write_attr(file_, path_, name, H5T_NATIVE_INT64, &v);
  }
  // Variable-length UTF-8, as h5py writes a str: h5py then returns str, not
  // bytes.
  void
  Hdf5File::write_attribute(const std::string &name, const std::string &v)
  {
    Handle type{H5Tcopy(H5T_C_S1), H5Tclose};
    H5Tset_size(type.id, H5T_VARIABLE);
    H5Tset_cset(type.id, H5T_CSET_UTF8);
    const char *text = v.c_str();
    write_attr(file_, path_, name, type.id, &text);
  }

  void
  Hdf5File::write_attribute_on(const std::string &object,
                               const std::string &name,
                               const std::string &v)
  {
    Handle o{H5Oopen(file_, object.c_str(), H5P_DEFAULT), H5Oclose};
    if (o.id < 0)
      fail(path_, "cannot open " + object + " for its attribute " + name);
    Handle type{H5Tcopy(H5T_C_S1), H5Tclose};
    H5Tset_size(type.id, H5T_VARIABLE);
    H5Tset_cset(type.id, H5T_CSET_UTF8);
    const char *text = v.c_str();
    write_attr(o.id, path_ + ":" + object, name, type.id, &text);
  }

  bool
  Hdf5File::exists(const std::string &p) const
  {
    return H5Lexists(file_, p.c_str(), H5P_DEFAULT) > 0;
  }
  std::vector<std::string>
  Hdf5File::members(const std::string &group) const
  {
    std::vector<std::string> names;
    if (!exists(group))
      return names;
    Handle     g{H5Gopen2(file_, group.c_str(), H5P_DEFAULT), H5Gclose};
    H5G_info_t info;
    if (g.id < 0 || H5Gget_info(g.id, &info) < 0)
      throw InputError(path_, "", "cannot list group " + group);
    for (hsize_t k = 0; k < info.nlinks; ++k)
      {
        const ssize_t n = H5Lget_name_by_idx(
          g.id, ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
        std::string name(std::size_t(n > 0 ? n : 0), '\0');
        H5Lget_name_by_idx(g.id,
                           ".",
                           H5_INDEX_NAME,
                           H5_ITER_INC,
                           k,
                           name.data(),
                           name.size() + 1,
                           H5P_DEFAULT);
        names.push_back(name);
      }
    return names;
  }

  bool
  Hdf5File::has_attribute(const std::string &n) const
  {
    return H5Aexists(file_, n.c_str()) > 0;
  }

  std::vector<std::string>
  Hdf5File::numeric_attribute_names() const
  {
    std::vector<std::string> names;
    auto                     collect = [](hid_t       location,
                      const char *name,
                      const H5A_info_t *,
                      void *data) -> herr_t {
      const hid_t a = H5Aopen(location, name, H5P_DEFAULT);
      const hid_t type = H5Aget_type(a);
      if (H5Tget_class(type) == H5T_FLOAT)
        static_cast<std::vector<std::string> *>(data)->push_back(name);
      H5Tclose(type);
      H5Aclose(a);
      return 0;
    };
    hsize_t index = 0;
    H5Aiterate2(file_, H5_INDEX_NAME, H5_ITER_INC, &index, collect, &names);
    return names;
  }

  std::vector<std::uint64_t>
  Hdf5File::dims(const std::string &p) const
  {
    if (!exists(p))
      throw InputError(path_, "", "missing dataset " + p);
    Handle               set{H5Dopen2(file_, p.c_str(), H5P_DEFAULT), H5Dclose};
    Handle               space{H5Dget_space(set.id), H5Sclose};
    const int            rank = H5Sget_simple_extent_ndims(space.id);
    std::vector<hsize_t> d(rank > 0 ? rank : 0);
    H5Sget_simple_extent_dims(space.id, d.data(), nullptr);
    return {d.begin(), d.end()};
  }

  std::vector<double>
  Hdf5File::read_double(const std::string &p) const
  {
    return read_dataset<double>(file_, path_, p, H5T_NATIVE_DOUBLE);
  }
  std::vector<std::int64_t>
  Hdf5File::read_int64(const std::string &p) const
  {
    return read_dataset<std::int64_t>(file_, path_, p, H5T_NATIVE_INT64);
  }
  std::vector<std::uint8_t>
  Hdf5File::read_uint8(const std::string &p) const
  {
    return read_dataset<std::uint8_t>(file_, path_, p, H5T_NATIVE_UINT8);
  }
  std::vector<std::uint32_t>
  Hdf5File::read_uint32(const std::string &p) const
  {
    return read_dataset<std::uint32_t>(file_, path_, p, H5T_NATIVE_UINT32);
  }
  double
  Hdf5File::read_attribute_double(const std::string &n) const
  {
    return read_attr<double>(file_, path_, n, H5T_NATIVE_DOUBLE);
  }
  std::int64_t
  Hdf5File::read_attribute_int64(const std::string &n) const
  {
    return read_attr<std::int64_t>(file_, path_, n, H5T_NATIVE_INT64);
  }
  // Both kinds of string attribute: variable length (ours, h5py's str) and
  // fixed length (np.bytes_: NULLPAD, no terminator, so the memory type needs
  // one byte more). A scalar or a one-element array.
  std::string
  Hdf5File::read_attribute_string(const std::string &n) const
  {
    return read_attribute_string_on("/", n);
  }

  std::string
  Hdf5File::read_attribute_string_on(const std::string &object,
                                     const std::string &n) const
  {
    if (object != "/" && !exists(object))
      throw InputError(path_, "", "missing " + object);
    Handle o{H5Oopen(file_, object.c_str(), H5P_DEFAULT), H5Oclose};
    if (o.id < 0)
      throw InputError(path_, "", "cannot open " + object);
    if (H5Aexists(o.id, n.c_str()) <= 0)
      throw InputError(path_, "", "missing attribute " + n);
    Handle a{H5Aopen(o.id, n.c_str(), H5P_DEFAULT), H5Aclose};
    Handle type{H5Aget_type(a.id), H5Tclose};
    Handle space{H5Aget_space(a.id), H5Sclose};
    if (H5Tget_class(type.id) != H5T_STRING)
      throw InputError(path_, "", "attribute " + n + " is not a string");
    if (H5Sget_simple_extent_npoints(space.id) != 1)
      throw InputError(path_, "", "attribute " + n + " is not a single string");
    Handle mem{H5Tcopy(H5T_C_S1), H5Tclose};
    H5Tset_cset(mem.id, H5Tget_cset(type.id));
    std::string s;
    if (H5Tis_variable_str(type.id) > 0)
      {
        H5Tset_size(mem.id, H5T_VARIABLE);
        char *text = nullptr;
        if (H5Aread(a.id, mem.id, &text) < 0)
          throw InputError(path_, "", "cannot read attribute " + n);
        if (text)
          s = text;
        H5free_memory(text);
      }
    else
      {
        const std::size_t size = H5Tget_size(type.id);
        s.assign(size + 1, '\0');
        H5Tset_size(mem.id, size + 1);
        H5Tset_strpad(mem.id, H5T_STR_NULLTERM);
        if (H5Aread(a.id, mem.id, s.data()) < 0)
          throw InputError(path_, "", "cannot read attribute " + n);
      }
    const auto end = s.find('\0');
    if (end != std::string::npos)
      s.resize(end);
    return s;
  }

} // namespace shearband
