#pragma once

// The World Magnetic Model (WMM): the Earth's main field as a degree-12 spherical-harmonic
// expansion with a linear secular variation, valid for five years from its epoch. The algorithm
// follows the WMM technical report (NOAA/BGS): geodetic to geocentric coordinates on WGS84,
// Schmidt semi-normalised associated Legendre functions, field in the geocentric frame, rotated
// back to the geodetic north/east/down frame.

#include <array>
#include <optional>
#include <string>
#include <string_view>

#include "geomag/reference.hpp"

namespace maghead::geomag {

/// A point on or above the Earth, as a GNSS receiver reports it.
struct GeodeticPosition {
    double latitude_deg = 0.0;   ///< geodetic latitude, -90 to 90, north positive
    double longitude_deg = 0.0;  ///< longitude, east positive (any finite value; wrapped)
    double height_km = 0.0;      ///< height above the WGS84 ellipsoid, km (not above sea level)
};

/// The magnetic elements at a point and date, in the geodetic north/east/down frame.
struct MagneticElements {
    double north_nt = 0.0;         ///< X, nT
    double east_nt = 0.0;          ///< Y, nT
    double down_nt = 0.0;          ///< Z, nT
    double horizontal_nt = 0.0;    ///< H = sqrt(X^2 + Y^2), nT
    double total_nt = 0.0;         ///< F = sqrt(H^2 + Z^2), nT
    double inclination_deg = 0.0;  ///< I, dip below the horizontal positive
    double declination_deg = 0.0;  ///< D, east of true north positive
    /// Grid variation (declination against the polar stereographic grid north), defined only at
    /// |latitude| >= 55 deg, as in the WMM report.
    std::optional<double> grid_variation_deg;

    // Secular variation: the yearly rate of change of each element.
    double north_nt_per_year = 0.0;
    double east_nt_per_year = 0.0;
    double down_nt_per_year = 0.0;
    double horizontal_nt_per_year = 0.0;
    double total_nt_per_year = 0.0;
    double inclination_deg_per_year = 0.0;
    double declination_deg_per_year = 0.0;
};

/// Why a field could not be computed. The model refuses, rather than silently extrapolates,
/// outside the range its authors validated.
enum class FieldError {
    none,
    date_before_epoch,      ///< decimal year earlier than the model epoch
    date_after_validity,    ///< decimal year later than epoch + 5 years
    latitude_out_of_range,  ///< |latitude| > 90 deg
    height_out_of_range,    ///< height outside the model's -1 km to 850 km
    not_finite,             ///< an input is NaN or infinite
};

/// A short human-readable explanation of a FieldError.
std::string_view describe(FieldError error);

/// The outcome of MagneticModel::field: the elements, or the reason there are none.
struct [[nodiscard]] FieldResult {
    std::optional<MagneticElements> elements;
    FieldError error = FieldError::none;

    bool ok() const { return error == FieldError::none; }
    explicit operator bool() const { return ok(); }
    const MagneticElements* operator->() const { return &*elements; }
    const MagneticElements& operator*() const { return *elements; }
};

struct ParseResult;

/// A spherical-harmonic main-field model read from a WMM coefficient (.COF) file.
class MagneticModel {
public:
    static constexpr int kMaxDegree = 12;
    static constexpr int kCoefficientCount = (kMaxDegree + 1) * (kMaxDegree + 2) / 2;
    static constexpr double kValidityYears = 5.0;

    /// WMM2025, built into the library from data/wmm/WMM2025.COF (no file is read at run time).
    static const MagneticModel& wmm2025();

    /// Parses the text of a WMM .COF file: a header line "epoch name release-date", then lines
    /// "n m g h gdot hdot" (nT, nT/year) for 1 <= n <= 12, 0 <= m <= n, ended by a line of 9s
    /// or by the end of the text. Every (n, m) must appear exactly once.
    static ParseResult parseCof(std::string_view text);

    /// The field at a position and decimal year (see decimalYear()). No heap allocation.
    FieldResult field(const GeodeticPosition& where, double decimal_year) const;

    double epoch() const { return epoch_; }
    double validUntil() const { return epoch_ + kValidityYears; }
    const std::string& name() const { return name_; }
    const std::string& releaseDate() const { return release_date_; }

private:
    MagneticModel() = default;

    double epoch_ = 0.0;
    std::string name_;
    std::string release_date_;
    // Indexed by n (n + 1) / 2 + m; index 0 (n = 0) is unused and zero.
    std::array<double, kCoefficientCount> g_{};
    std::array<double, kCoefficientCount> h_{};
    std::array<double, kCoefficientCount> g_dot_{};
    std::array<double, kCoefficientCount> h_dot_{};
};

/// The outcome of parsing a coefficient file: the model, or a message naming the bad line.
struct [[nodiscard]] ParseResult {
    std::optional<MagneticModel> model;
    std::string error;  ///< empty on success
};

/// A calendar date and UTC time of day.
struct CalendarDate {
    int year = 2025;
    int month = 1;  ///< 1 to 12
    int day = 1;    ///< 1 to the length of the month
    int hour = 0;
    int minute = 0;
    double second = 0.0;
};

/// The decimal year the WMM takes: year + (day of year - 1 + time of day) / days in that year.
/// Empty for an impossible date (month 13, 30 February, hour 24, ...).
std::optional<double> decimalYear(const CalendarDate& date);

/// The filter's reference from the model's elements: declination and inclination in radians,
/// intensity F in the magnetometer's units given how many nT one unit is (1000 for uT).
/// Empty when nt_per_unit is not a positive finite number.
std::optional<GeomagneticReference> toReference(const MagneticElements& elements, double nt_per_unit);

}  // namespace maghead::geomag
