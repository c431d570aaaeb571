// A small RAII layer over the HDF5 C API: flat 1-D/2-D datasets of double and
// int64, scalar and string attributes. Used for checkpoints, snapshots,
// fields.h5 and prediction.h5. Errors throw RunError (or InputError on read)
// naming the file and the object.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace shearband
{

  class Hdf5File
  {
  public:
    enum class Mode
    {
      read,
      truncate
    };
    Hdf5File(const std::string &path, Mode mode);
    ~Hdf5File();
    Hdf5File(const Hdf5File &) = delete;
    Hdf5File &
    operator=(const Hdf5File &) = delete;

    void
    create_group(const std::string &path);
    // dims empty = 1-D of data.size(); otherwise the product must match.
    void
    write(const std::string         &path,
          const std::vector<double> &data,
          std::vector<std::uint64_t> dims = {});
    void
    write(const std::string               &path,
          const std::vector<std::int64_t> &data,
          std::vector<std::uint64_t>       dims = {});
    void
    write(const std::string &path, const std::vector<std::uint8_t> &data);
    void
    write(const std::string &path, const std::vector<std::uint32_t> &data);
    void
    write_attribute(const std::string &name, double value);
    void
    write_attribute(const std::string &name, std::int64_t value);
    void
    write_attribute(const std::string &name, const std::string &value);
    // A string attribute on the dataset or group at `object` (e.g. a dataset's
    // units).
    void
    write_attribute_on(const std::string &object,
                       const std::string &name,
                       const std::string &value);

    bool
    exists(const std::string &path) const;
    std::vector<std::string>
    members(const std::string &group) const; // names in a group
    std::vector<std::uint64_t>
    dims(const std::string &path) const;
    std::vector<double>
    read_double(const std::string &path) const;
    std::vector<std::int64_t>
    read_int64(const std::string &path) const;
    std::vector<std::uint8_t>
    read_uint8(const std::string &path) const;
    std::vector<std::uint32_t>
    read_uint32(const std::string &path) const;
    double
    read_attribute_double(const std::string &name) const;
    std::int64_t
    read_attribute_int64(const std::string &name) const;
    std::string
    read_attribute_string(const std::string &name) const;
    std::string
    read_attribute_string_on(const std::string &object,
                             const std::string &name) const;
    bool
    has_attribute(const std::string &name) const;
    std::vector<std::string>
    numeric_attribute_names() const; // root attributes of floating-point type

    const std::string &
    path() const
    {
      return path_;
    }

  private:
    std::int64_t file_ = -1;
    std::string  path_;
  };

} // namespace shearband
