#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "geomag/wmm.hpp"

using maghead::geomag::CalendarDate;
using maghead::geomag::decimalYear;
using maghead::geomag::FieldError;
using maghead::geomag::GeodeticPosition;
using maghead::geomag::MagneticElements;
using maghead::geomag::MagneticModel;

namespace {

std::string readFile(const std::string& path) {
    std::ifstream in(path);
    REQUIRE(in.good());
    std::stringstream buffer;
    buffer << in.rdbuf();
    return buffer.str();
}

// One row of the official WMM2025_TEST_VALUES.txt (19 fields; grid variation NaN where undefined).
struct OfficialValue {
    double year, height_km, latitude_deg, longitude_deg;
    double x, y, z, h, f, inclination, declination, grid_variation;
    double x_dot, y_dot, z_dot, h_dot, f_dot, inclination_dot, declination_dot;
};

std::vector<OfficialValue> readOfficialValues() {
    std::ifstream in(std::string(MAGHEAD_DATA_DIR) + "/wmm/WMM2025_TEST_VALUES.txt");
    REQUIRE(in.good());
    std::vector<OfficialValue> rows;
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream fields(line);
        std::vector<double> v;
        std::string token;
        while (fields >> token) v.push_back(token == "NaN" ? std::nan("") : std::stod(token));
        REQUIRE(v.size() == 19);
        rows.push_back({v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12],
                        v[13], v[14], v[15], v[16], v[17], v[18]});
    }
    return rows;
}

// The file prints nT to 0.1 and degrees to 0.01: ours must round to the printed value, so may
// differ by at most half a unit of the last digit (a hair more for the rounding of a tie).
constexpr double kNtTolerance = 0.05 + 1e-6;
constexpr double kDegTolerance = 0.005 + 1e-6;

void checkClose(const char* what, double expected, double got, double tolerance) {
    INFO(what << ": expected " << expected << ", got " << got << " (tolerance " << tolerance << ")");
    CHECK(std::abs(got - expected) <= tolerance);
}

}  // namespace

TEST_CASE("WMM2025 reproduces every official test value", "[geomag]") {
    const std::vector<OfficialValue> rows = readOfficialValues();
    REQUIRE(rows.size() == 12);
    const MagneticModel& model = MagneticModel::wmm2025();
    for (const OfficialValue& row : rows) {
        INFO("date " << row.year << ", height " << row.height_km << " km, lat " << row.latitude_deg
                     << ", lon " << row.longitude_deg);
        const auto result = model.field({row.latitude_deg, row.longitude_deg, row.height_km}, row.year);
        REQUIRE(result.ok());
        const MagneticElements& e = *result;
        checkClose("X", row.x, e.north_nt, kNtTolerance);
        checkClose("Y", row.y, e.east_nt, kNtTolerance);
        checkClose("Z", row.z, e.down_nt, kNtTolerance);
        checkClose("H", row.h, e.horizontal_nt, kNtTolerance);
        checkClose("F", row.f, e.total_nt, kNtTolerance);
        checkClose("I", row.inclination, e.inclination_deg, kDegTolerance);
        checkClose("D", row.declination, e.declination_deg, kDegTolerance);
        if (std::isnan(row.grid_variation)) {
            CHECK_FALSE(e.grid_variation_deg.has_value());
        } else {
            REQUIRE(e.grid_variation_deg.has_value());
            checkClose("GV", row.grid_variation, *e.grid_variation_deg, kDegTolerance);
        }
        checkClose("Xdot", row.x_dot, e.north_nt_per_year, kNtTolerance);
        checkClose("Ydot", row.y_dot, e.east_nt_per_year, kNtTolerance);
        checkClose("Zdot", row.z_dot, e.down_nt_per_year, kNtTolerance);
        checkClose("Hdot", row.h_dot, e.horizontal_nt_per_year, kNtTolerance);
        checkClose("Fdot", row.f_dot, e.total_nt_per_year, kNtTolerance);
        checkClose("Idot", row.inclination_dot, e.inclination_deg_per_year, kDegTolerance);
        checkClose("Ddot", row.declination_dot, e.declination_deg_per_year, kDegTolerance);
    }
}

TEST_CASE("WMM2025 header and validity window", "[geomag]") {
    const MagneticModel& model = MagneticModel::wmm2025();
    CHECK(model.name() == "WMM-2025");
    CHECK(model.epoch() == 2025.0);
    CHECK(model.validUntil() == 2030.0);
}

TEST_CASE("WMM refuses dates and positions outside its validity, saying why", "[geomag]") {
    const MagneticModel& model = MagneticModel::wmm2025();
    const GeodeticPosition berlin{52.5, 13.4, 0.05};
    CHECK(model.field(berlin, 2025.0).ok());
    CHECK(model.field(berlin, 2030.0).ok());

    const auto early = model.field(berlin, 2024.99);
    CHECK(early.error == FieldError::date_before_epoch);
    CHECK_FALSE(early.elements.has_value());
    CHECK_FALSE(static_cast<bool>(early));
    const auto late = model.field(berlin, 2030.01);
    CHECK(late.error == FieldError::date_after_validity);
    CHECK_FALSE(late.elements.has_value());

    CHECK(model.field({90.5, 0.0, 0.0}, 2026.0).error == FieldError::latitude_out_of_range);
    CHECK(model.field({0.0, 0.0, 851.0}, 2026.0).error == FieldError::height_out_of_range);
    CHECK(model.field({0.0, 0.0, -1.5}, 2026.0).error == FieldError::height_out_of_range);
    CHECK(model.field({std::nan(""), 0.0, 0.0}, 2026.0).error == FieldError::not_finite);
    CHECK(model.field(berlin, std::numeric_limits<double>::infinity()).error == FieldError::not_finite);

    CHECK(maghead::geomag::describe(FieldError::date_after_validity).find("validity") !=
          std::string_view::npos);
    CHECK(maghead::geomag::describe(FieldError::date_before_epoch) !=
          maghead::geomag::describe(FieldError::date_after_validity));
}

TEST_CASE("WMM2025 at Harbin, the paper's test site, is plausible", "[geomag]") {
    // 45.75 N 126.63 E in mid-2025. Magnetic charts of north-east China put the declination at
    // about 11 deg west, the dip at about 63 to 64 deg and the intensity at about 55 uT. The
    // bounds are wide on purpose: this checks signs and magnitudes at a real site (the model
    // gives D -11.32, I 63.58, F 55550 nT); the official values above test the precision.
    const auto result = MagneticModel::wmm2025().field({45.75, 126.63, 0.15}, 2025.5);
    REQUIRE(result.ok());
    INFO("D " << result->declination_deg << " deg, I " << result->inclination_deg << " deg, F "
              << result->total_nt << " nT");
    CHECK(result->declination_deg < -9.5);
    CHECK(result->declination_deg > -13.0);
    CHECK(result->inclination_deg > 61.0);
    CHECK(result->inclination_deg < 65.5);
    CHECK(result->total_nt > 53000.0);
    CHECK(result->total_nt < 58000.0);
}

TEST_CASE("WMM is finite and continuous at the geographic poles", "[geomag]") {
    const MagneticModel& model = MagneticModel::wmm2025();
    for (const double latitude : {90.0, -90.0}) {
        const double near = latitude > 0 ? latitude - 1e-6 : latitude + 1e-6;
        const auto at_pole = model.field({latitude, 30.0, 0.0}, 2026.0);
        const auto beside = model.field({near, 30.0, 0.0}, 2026.0);
        REQUIRE(at_pole.ok());
        REQUIRE(beside.ok());
        INFO("latitude " << latitude << ": X " << at_pole->north_nt << "/" << beside->north_nt << ", Y "
                         << at_pole->east_nt << "/" << beside->east_nt << ", Z " << at_pole->down_nt << "/"
                         << beside->down_nt);
        CHECK(std::abs(at_pole->north_nt - beside->north_nt) < 0.01);
        CHECK(std::abs(at_pole->east_nt - beside->east_nt) < 0.01);
        CHECK(std::abs(at_pole->down_nt - beside->down_nt) < 0.01);
        CHECK(std::abs(at_pole->down_nt) > 40000.0);
    }
}

TEST_CASE("A pure axial dipole gives the textbook field", "[geomag]") {
    // g(1,0) alone: X = -g10 (a/r)^3 cos(lat'), Z = -2 g10 (a/r)^3 sin(lat'), Y = 0. At the
    // equator and at the pole geocentric and geodetic latitude coincide, so the formula is exact.
    const auto parsed = MagneticModel::parseCof(
        "2025.0 DIPOLE 01/01/2025\n"
        "  1  0  -30000.0  0.0  10.0  0.0\n"
        "  1  1       0.0  0.0   0.0  0.0\n");
    REQUIRE(parsed.model.has_value());
    const double reference_radius = 6371.2;

    const double equator_radius = 6378.137;
    const auto equator = parsed.model->field({0.0, 45.0, 0.0}, 2025.0);
    REQUIRE(equator.ok());
    const double expected_x = 30000.0 * std::pow(reference_radius / equator_radius, 3);
    CHECK(equator->north_nt == Approx(expected_x).epsilon(1e-12));
    CHECK(std::abs(equator->east_nt) < 1e-9);
    CHECK(std::abs(equator->down_nt) < 1e-9);

    const double polar_radius = 6378.137 * (1.0 - 1.0 / 298.257223563);
    const auto pole = parsed.model->field({90.0, 0.0, 0.0}, 2025.0);
    REQUIRE(pole.ok());
    CHECK(pole->down_nt == Approx(60000.0 * std::pow(reference_radius / polar_radius, 3)).epsilon(1e-12));
    CHECK(std::abs(pole->north_nt) < 1e-6);

    // Secular variation is linear in time: at epoch + 2 years g10 is -29980.
    const auto later = parsed.model->field({0.0, 45.0, 0.0}, 2027.0);
    REQUIRE(later.ok());
    CHECK(later->north_nt == Approx(expected_x * 29980.0 / 30000.0).epsilon(1e-12));
    CHECK(later->north_nt_per_year == Approx(-10.0 * expected_x / 30000.0).epsilon(1e-12));
}

TEST_CASE("parseCof reads the shipped WMM2025.COF exactly as the built-in model", "[geomag]") {
    const auto parsed = MagneticModel::parseCof(readFile(std::string(MAGHEAD_DATA_DIR) + "/wmm/WMM2025.COF"));
    REQUIRE(parsed.error.empty());
    REQUIRE(parsed.model.has_value());
    CHECK(parsed.model->releaseDate() == "11/13/2024");
    const GeodeticPosition where{-33.9, 18.4, 1.2};
    const auto from_text = parsed.model->field(where, 2028.3);
    const auto built_in = MagneticModel::wmm2025().field(where, 2028.3);
    REQUIRE(from_text.ok());
    REQUIRE(built_in.ok());
    CHECK(from_text->north_nt == built_in->north_nt);
    CHECK(from_text->east_nt == built_in->east_nt);
    CHECK(from_text->down_nt == built_in->down_nt);
}

TEST_CASE("parseCof rejects bad coefficient text with the line and the reason", "[geomag]") {
    const std::string header = "2025.0 TEST 01/01/2025\n";
    const std::string degree_one = "1 0 -29351.8 0.0 12.0 0.0\n1 1 -1410.8 4545.4 9.7 -21.5\n";

    struct Case {
        std::string text;
        std::string expected_fragment;
    };
    const std::vector<Case> cases = {
        {"", "empty"},
        {"\n\n", "empty"},
        {"WMM 2025\n", "line 1"},
        {header, "no coefficients"},
        {header + "1 0 -29351.8 0.0 12.0\n", "line 2: expected 6 fields"},
        {header + "1 0 -29351.8 abc 12.0 0.0\n", "'abc'"},
        {header + "1 0 -29351.8 nan 12.0 0.0\n", "'nan'"},
        {header + "13 0 1.0 0.0 0.0 0.0\n", "degree 13"},
        {header + "2 3 1.0 0.0 0.0 0.0\n", "order 3"},
        {header + "1.5 0 1.0 0.0 0.0 0.0\n", "integers"},
        {header + degree_one + "1 1 1.0 0.0 0.0 0.0\n", "line 4: coefficient n=1 m=1 repeated"},
        {header + degree_one + "2 0 1.0 0.0 0.0 0.0\n2 2 1.0 0.0 0.0 0.0\n", "n=2 m=1 missing"},
    };
    for (const Case& c : cases) {
        const auto parsed = MagneticModel::parseCof(c.text);
        INFO("text:\n"
             << c.text << "\nerror: " << parsed.error << "\nexpected it to contain: " << c.expected_fragment);
        CHECK_FALSE(parsed.model.has_value());
        CHECK(parsed.error.find(c.expected_fragment) != std::string::npos);
    }

    // Text after the end marker is ignored, as in NOAA's files.
    const auto with_trailer = MagneticModel::parseCof(header + degree_one + "999999999\ngarbage\n");
    INFO(with_trailer.error);
    CHECK(with_trailer.model.has_value());
}

TEST_CASE("decimalYear follows the WMM convention and rejects impossible dates", "[geomag]") {
    CHECK(decimalYear({2025, 1, 1}).value() == 2025.0);
    // 2 July 2025 noon: 182.5 days into a 365-day year.
    CHECK(decimalYear({2025, 7, 2, 12, 0, 0.0}).value() == Approx(2025.0 + 182.5 / 365.0).epsilon(1e-15));
    // 2024 is a leap year: 31 December is day 366.
    CHECK(decimalYear({2024, 12, 31}).value() == Approx(2024.0 + 365.0 / 366.0).epsilon(1e-15));
    CHECK(decimalYear({2028, 2, 29}).has_value());
    CHECK(decimalYear({2100, 3, 1}).value() == Approx(2100.0 + 59.0 / 365.0).epsilon(1e-15));  // not leap
    CHECK(decimalYear({2000, 3, 1}).value() == Approx(2000.0 + 60.0 / 366.0).epsilon(1e-15));  // leap

    CHECK_FALSE(decimalYear({2025, 2, 29}).has_value());
    CHECK_FALSE(decimalYear({2025, 13, 1}).has_value());
    CHECK_FALSE(decimalYear({2025, 0, 1}).has_value());
    CHECK_FALSE(decimalYear({2025, 4, 31}).has_value());
    CHECK_FALSE(decimalYear({2025, 1, 0}).has_value());
    CHECK_FALSE(decimalYear({2025, 1, 1, 24, 0, 0.0}).has_value());
    CHECK_FALSE(decimalYear({2025, 1, 1, 0, 60, 0.0}).has_value());
    CHECK_FALSE(decimalYear({2025, 1, 1, 0, 0, -1.0}).has_value());
    CHECK_FALSE(decimalYear({2025, 1, 1, 0, 0, std::nan("")}).has_value());
}

TEST_CASE("toReference gives the filter's reference in the magnetometer's units", "[geomag]") {
    const auto result = MagneticModel::wmm2025().field({45.75, 126.63, 0.15}, 2025.5);
    REQUIRE(result.ok());
    const auto reference = maghead::geomag::toReference(*result, 1000.0);  // a magnetometer in uT
    REQUIRE(reference.has_value());
    CHECK(reference->intensity == Approx(result->total_nt / 1000.0).epsilon(1e-15));
    // The reference's NED vector is the model's X, Y, Z: the conventions of reference.hpp and
    // of the WMM agree (inclination positive down, declination positive east).
    const Eigen::Vector3d ned = reference->fieldNedTrue() * 1000.0;
    CHECK(ned.x() == Approx(result->north_nt).epsilon(1e-12));
    CHECK(ned.y() == Approx(result->east_nt).epsilon(1e-12));
    CHECK(ned.z() == Approx(result->down_nt).epsilon(1e-12));

    CHECK_FALSE(maghead::geomag::toReference(*result, 0.0).has_value());
    CHECK_FALSE(maghead::geomag::toReference(*result, -1.0).has_value());
    CHECK_FALSE(maghead::geomag::toReference(*result, std::nan("")).has_value());
}
