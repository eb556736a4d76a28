// The archive browser: studies and series of the DICOMweb archives the server was started with
// (`voxcast serve --dicomweb URL`), searched through the server, and a series opened by having
// the server retrieve it (it is then a server volume like any other). Hidden when the server has
// no archive, or when there is no voxcast server behind the page.

import * as api from './api.js';

const $ = (id) => document.getElementById(id);

/** `YYYYMMDD` as `YYYY-MM-DD`; anything else as it is. */
export function formatDate(d) {
  return /^\d{8}$/.test(d ?? '') ? `${d.slice(0, 4)}-${d.slice(4, 6)}-${d.slice(6)}` : (d ?? '');
}

function cell(text, title = '') {
  const td = document.createElement('td');
  td.textContent = text;
  if (title) td.title = title;
  return td;
}

function button(label, title, onClick) {
  const b = document.createElement('button');
  b.type = 'button';
  b.textContent = label;
  b.title = title;
  b.addEventListener('click', onClick);
  return b;
}

function count(n) {
  return n === null || n === undefined ? '' : String(n);
}

export class Pacs {
  /**
   * `open(volume)` is called with the server's Volume of a retrieved series; `status(text,
   * error)` reports progress and failures.
   */
  constructor({ open, status }) {
    this.open = open;
    this.status = status;
    this.servers = [];
    this.study = null;
    $('pacs-search').addEventListener('click', () => this.search());
    for (const id of ['pacs-name', 'pacs-id', 'pacs-date', 'pacs-modality']) {
      $(id).addEventListener('keydown', (e) => { if (e.key === 'Enter') this.search(); });
    }
  }

  /** Asks the server for its archives; shows the browser when it has one. */
  async start() {
    this.servers = await api.dicomwebServers();
    $('pacs').hidden = this.servers.length === 0;
    $('pacs-server').replaceChildren(...this.servers.map((s) => new Option(s.url, s.id)));
  }

  say(text, error = false) {
    $('pacs-status').textContent = text;
    $('pacs-status').classList.toggle('error', error);
  }

  /** Searches the chosen archive with the form's fields. */
  async search() {
    const server = $('pacs-server').value;
    const query = {
      PatientName: $('pacs-name').value.trim(),
      PatientID: $('pacs-id').value.trim(),
      // 2024-01-31 as DICOM's 20240131; a range's separator stays.
      StudyDate: $('pacs-date').value.trim().replace(/(\d{4})-(\d{2})-(\d{2})/g, '$1$2$3'),
      ModalitiesInStudy: $('pacs-modality').value.trim().toUpperCase(),
    };
    this.say('searching…');
    $('pacs-series').replaceChildren();
    try {
      const studies = await api.searchStudies(server, query);
      this.showStudies(server, studies);
      this.say(studies.length ? `${studies.length} ${studies.length === 1 ? 'study' : 'studies'}` : 'no study matches');
    } catch (err) {
      $('pacs-studies').replaceChildren();
      this.say(`${err.message ?? err}`, true);
    }
  }

  showStudies(server, studies) {
    $('pacs-studies').replaceChildren(...studies.map((s) => {
      const tr = document.createElement('tr');
      tr.dataset.study = s.study_uid;
      tr.append(
        cell(`${s.patient_name || '(no name)'}${s.patient_id ? ` (${s.patient_id})` : ''}`, s.accession ? `accession ${s.accession}` : ''),
        cell(formatDate(s.study_date)),
        cell(s.description || '(no description)', s.study_uid),
        cell(`${count(s.series)}${s.modalities.length ? ` ${s.modalities.join(', ')}` : ''}`.trim(), 'series, and the modalities the study holds'),
      );
      const td = document.createElement('td');
      td.append(button('list', 'list the series of this study', () => this.listSeries(server, s)));
      tr.append(td);
      return tr;
    }));
  }

  async listSeries(server, study) {
    this.study = study;
    this.say(`series of ${study.description || study.study_uid}…`);
    try {
      const series = await api.studySeries(server, study.study_uid);
      $('pacs-series').replaceChildren(...series.map((s) => {
        const tr = document.createElement('tr');
        tr.dataset.series = s.series_uid;
        tr.append(
          cell(s.number === null ? '' : `#${s.number}`),
          cell(s.modality),
          cell(s.description || '(no description)', s.series_uid),
          cell(s.instances === null ? '' : `${s.instances} images`),
        );
        const td = document.createElement('td');
        td.append(button('open', 'retrieve this series into the server and open it', () => this.retrieve(server, study, s)));
        tr.append(td);
        return tr;
      }));
      this.say(`${series.length} series in ${study.description || 'the study'} (${formatDate(study.study_date)})`);
    } catch (err) {
      this.say(`${err.message ?? err}`, true);
    }
  }

  async retrieve(server, study, series) {
    const what = series.description || series.series_uid;
    this.say(`retrieving ${what}${series.instances ? ` (${series.instances} images)` : ''}…`);
    try {
      const volume = await api.retrieveSeries(server, study.study_uid, series.series_uid);
      this.say(`retrieved ${what}: ${volume.dims.join('×')}`);
      await this.open(volume);
    } catch (err) {
      this.say(`${err.message ?? err}`, true);
    }
  }
}
