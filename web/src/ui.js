// Shared bits of the page: the notice line, confirmation dialog, operator actions.
import { ApiError } from './api.js';

let noticeTimer;

// Enter in a dialog submits its first submit button: only the main action is one, the others close by click.
for (const button of document.querySelectorAll('dialog button.secondary[value]')) {
  button.type = 'button';
  button.addEventListener('click', () => button.closest('dialog').close(button.value));
}

export function notify(text, kind = 'info') {
  const notice = document.getElementById('notice');
  notice.textContent = text;
  notice.className = `notice ${kind}`;
  notice.hidden = false;
  clearTimeout(noticeTimer);
  noticeTimer = setTimeout(() => { notice.hidden = true; }, kind === 'error' ? 12000 : 5000);
}

export function confirmAction(text, okLabel) {
  const dialog = document.getElementById('confirm-dialog');
  document.getElementById('confirm-text').textContent = text;
  document.getElementById('confirm-ok').textContent = okLabel;
  dialog.returnValue = '';
  dialog.showModal();
  return new Promise((resolve) => dialog.addEventListener('close', () => resolve(dialog.returnValue === 'ok'), { once: true }));
}

// The new name of a device, or null when cancelled.
export function askName(serial, current) {
  const dialog = document.getElementById('rename-dialog');
  const input = document.getElementById('rename-input');
  document.getElementById('rename-label').textContent = `Name of ${serial}`;
  input.value = current;
  dialog.returnValue = '';
  dialog.showModal();
  input.select();
  return new Promise((resolve) => dialog.addEventListener('close', () => resolve(dialog.returnValue === 'ok' ? input.value.trim() : null), { once: true }));
}

// Runs a REST action; a failure becomes a notice in words (the page keeps working).
export async function operatorAction(action) {
  try {
    return await action();
  } catch (error) {
    notify(error instanceof ApiError ? error.message : `Unexpected error: ${error.message}`, 'error');
    return undefined;
  }
}
